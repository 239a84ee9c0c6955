"""Test helper: count the guard's obstacle queries."""


def count_obstacle_queries(sim):
    """Record the number of candidates of each obstacle query the guard of ``sim`` asks
    (``Simulation._obstacle_violations``, one range query each); returns the list it fills."""
    calls = []
    real = sim._obstacle_violations

    def counted(pos, *a, **k):
        calls.append(pos.shape[0])
        return real(pos, *a, **k)

    sim._obstacle_violations = counted
    return calls

"""Edge corpora shared by the bit-exactness tests."""


def edge_values(bits):
    """0, +-1, MIN, MIN+1, MAX, MAX-1 and powers of two with their neighbours, for a
    signed integer of ``bits`` bits."""
    lo, hi = -(2 ** (bits - 1)), 2 ** (bits - 1) - 1
    vals = {0, 1, -1, lo, lo + 1, hi, hi - 1}
    for k in range(bits - 1):
        p = 2**k
        for v in (p - 1, p, p + 1, -p - 1, -p, -p + 1):
            vals.add(v)
    return sorted(v for v in vals if lo <= v <= hi)


EDGE16 = edge_values(16)
EDGE32 = edge_values(32)

"""Which dark surface a car is on: the black strip or the grey asphalt, a third level below B.

Both read on the black side of B (black 250, grey 400 counts with the defaults), so the CUSUM
pair (eqs. 3–4) cannot tell them apart: a car that overruns the teal strip onto the inner
asphalt believes it is outside. They are 150 counts apart, about one standard deviation of a
raw sample, so one sample says little but a few say enough: a sequential test sums the raw
samples' distances from the level halfway between black and grey,

    W(n) = Σ clip(z(k) − (black + grey)/2, ±clip)

(each term clipped so that a spike, or a sample of teal or white, weighs no more than a sample
well inside either level), and decides grey once W ≥ h, black once W ≤ −h. With Gaussian
noise of σ counts and a level difference Δ, W·Δ/σ² is the log-likelihood ratio of grey over
black; with h = 450 counts (σ = 150, Δ = 150, 3 % spikes of ±300) the test decides rightly
within 20 samples in about 94 % of tries and wrongly in about 3 % (tests/test_acquisition_level.py
holds it to 90 % and 5 %); 8 samples, the black strip crossed head on at 0.3 m/s, leave it
wrong or undecided one time in three. It is "a few samples" only at a slant. Its user
(`vehicle_agent/acquisition.py`) starts it afresh where the surface may have changed.
"""

from numba import njit

UNDECIDED = 0
GREY = 1
STRIP = -1
"""The black strip."""


@njit(cache=True)
def walk_step(walk, z, black_level, grey_level, clip):
    """W(n) = W(n−1) + clip(z − (black + grey)/2, ±clip)  [counts]."""
    term = z - 0.5 * (black_level + grey_level)
    return walk + min(max(term, -clip), clip)


@njit(cache=True)
def decide(walk, h):
    """GREY once W ≥ h, STRIP once W ≤ −h, else UNDECIDED."""
    if walk >= h:
        return GREY
    if walk <= -h:
        return STRIP
    return UNDECIDED

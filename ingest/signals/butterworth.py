"""The anti-alias filter in numpy: a Butterworth low-pass as second-order sections, run forwards and backwards.

``butter_sos`` is ``scipy.signal.butter(order, cutoff, fs=fs, output="sos")`` for an even
order, and ``sosfiltfilt`` is ``scipy.signal.sosfiltfilt(sos, x, padlen=padlen)`` (odd
extension at both ends, each pass started in the steady state of its first sample), equal to
them to rounding (``tests/ingest/test_butterworth.py``: the sections bit for bit, the filtered
signal to 1e-12 of its scale). They live here because importing ``scipy.signal`` imports
``scipy.stats`` (its peak finding uses it): 0.2 s of every command's start-up, ``inspect``'s
included, for one filter.

Each section runs in modal form (its state rotated and scaled by a normal matrix, as accurate
near the unit circle as scipy's direct form) and in blocks of ``BLOCK`` samples: within a
block the output is the block's input convolved with the section's impulse response (one
matrix product for every block at once) plus the response to the state the block starts in;
the states at the block starts follow one another by ``x_next = A^BLOCK x + (the block's
input's share)``, a linear recurrence solved by doubling (``log2`` of the number of blocks
small matrix products). Exact in exact arithmetic: no impulse response is cut short.
"""

from __future__ import annotations

from typing import Final, NamedTuple

import numpy as np
import numpy.typing as npt

Float1D = npt.NDArray[np.float64]
Float2D = npt.NDArray[np.float64]

#: Samples per block of the recursion: the matrix product costs ``BLOCK`` multiplications per sample.
BLOCK: Final = 32
#: Rows of a matrix product run at once (``_product``): 256 x 32 x 32 stays under OpenBLAS's threshold for threads.
_ROWS: Final = 256
#: A power of a section's matrix below this (2^-64) carries nothing a float64 state can hold beside its own value.
_NEGLIGIBLE: Final = 2.0**-64


def butter_sos(order: int, cutoff_hz: float, fs_hz: float) -> Float2D:
    """Digital Butterworth low-pass of even ``order``, cut off at ``cutoff_hz`` for samples at ``fs_hz``,
    as ``order / 2`` second-order sections ``[b0, b1, b2, 1, a1, a2]`` in scipy's order (the pole pair
    nearest the unit circle last, the gain in the first section)."""
    if order < 2 or order % 2:
        raise ValueError(f"order={order!r} must be even and at least 2")
    wn = 2.0 * cutoff_hz / fs_hz
    if not 0.0 < wn < 1.0:
        raise ValueError(f"cutoff {cutoff_hz!r} Hz must lie between 0 and the Nyquist frequency {fs_hz / 2!r} Hz")
    warped = 4.0 * np.tan(np.pi * wn / 2.0)  # pre-warped for the bilinear transform at fs = 2
    analog = warped * -np.exp(1j * np.pi * np.arange(-order + 1, order, 2) / (2 * order))
    poles = (4.0 + analog) / (4.0 - analog)
    gain = warped**order * float(np.real(1.0 / np.prod(4.0 - analog)))
    upper = poles[poles.imag > 0]
    upper = upper[np.argsort(-np.abs(1.0 - np.abs(upper)), kind="stable")]  # farthest from the circle first
    sos = np.zeros((order // 2, 6))
    sos[:, :3] = (1.0, 2.0, 1.0)  # every zero at z = -1
    sos[:, 3] = 1.0
    sos[:, 4] = -2.0 * upper.real
    sos[:, 5] = upper.real**2 + upper.imag**2
    sos[0, :3] *= gain
    return sos


class _Section(NamedTuple):
    """One second-order section in modal form: x' = A x + B u, y = C x + D u with A = r R(theta), a
    scaled rotation (normal, so its powers are as accurate as its entries), and the matrices that
    run it over a block of ``BLOCK`` samples (``_run``)."""

    toeplitz: Float2D  # (BLOCK, BLOCK): the block's output from its own input (the impulse response)
    drive: Float2D     # (BLOCK, 2): row j: A^(BLOCK-1-j) B, the state a block's input leaves
    observe: Float2D   # (BLOCK, 2): row k: C A^k, the block's output from the state it starts in
    a_block: Float2D   # A^BLOCK
    steady: Float1D    # the state a constant unit input holds: (I - A)^-1 B
    gain: float        # the DC gain: C steady + D


def _section(b0: float, b1: float, b2: float, a1: float, a2: float) -> _Section:
    """``(b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)``, a pair of complex poles, in modal form."""
    sigma = -a1 / 2.0
    omega = np.sqrt(a2 - sigma * sigma)
    if not omega > 0:
        raise ValueError(f"section a = [1, {a1!r}, {a2!r}] has real poles; only pairs of complex poles are run")
    a_m = np.array(((sigma, -omega), (omega, sigma)))
    b_v = np.array((1.0, 0.0))
    c1 = b1 - a1 * b0
    c_v = np.array((c1, (b2 - a2 * b0 + c1 * sigma) / omega))  # C (zI - A)^-1 B + D is the section
    powers = np.empty((BLOCK + 1, 2, 2))
    powers[0] = np.eye(2)
    for k in range(1, BLOCK + 1):
        powers[k] = a_m @ powers[k - 1]
    observe = np.einsum("j,kji->ki", c_v, powers[:BLOCK])
    impulse = np.concatenate(([b0], observe[:-1] @ b_v))  # h[0] = D, h[k] = C A^(k-1) B
    lag = np.arange(BLOCK)[:, None] - np.arange(BLOCK)[None, :]
    toeplitz = np.where(lag >= 0, impulse[np.clip(lag, 0, None)], 0.0)
    det = (1.0 - sigma) ** 2 + omega**2
    steady = np.array((1.0 - sigma, omega)) / det
    return _Section(toeplitz=toeplitz, drive=powers[BLOCK - 1::-1] @ b_v, observe=observe,
                    a_block=powers[BLOCK], steady=steady, gain=float(c_v @ steady + b0))


def _product(a: Float2D, b: Float2D) -> Float2D:
    """``a @ b`` in pieces of ``_ROWS`` rows: OpenBLAS runs a larger product on several threads, which on a
    machine whose cores are busy with other work waits for them (10x slower here for 3,000 x 32 x 32)."""
    if a.shape[0] <= _ROWS:
        return a @ b
    out = np.empty((a.shape[0], b.shape[1]))
    for i in range(0, a.shape[0], _ROWS):
        np.matmul(a[i:i + _ROWS], b, out=out[i:i + _ROWS])
    return out


def _run(sec: _Section, u: Float1D, x0: Float1D) -> Float1D:
    """The section's output for input ``u`` from state ``x0``."""
    size = u.size
    blocks = -(-size // BLOCK)
    padded = np.zeros(blocks * BLOCK)
    padded[:size] = u
    u_blk = padded.reshape(blocks, BLOCK)
    y = _product(u_blk, sec.toeplitz.T)
    # the states at the block starts: x[0] = x0, x[k] = A^BLOCK x[k-1] + (block k-1's input) @ drive
    states = np.empty((blocks, 2))
    states[0] = x0
    states[1:] = _product(u_blk[:-1], sec.drive)
    step, m = 1, sec.a_block
    # Doubling; once A^step is below 2^-64 what it carries further is below the rounding of the states
    # it is added to (and going on would reach subnormal numbers, 20x slower).
    while step < blocks and np.abs(m).max() >= _NEGLIGIBLE:
        states[step:] = states[step:] + _product(states[:-step], m.T)
        m = m @ m
        step *= 2
    y += _product(states, sec.observe.T)
    return y.ravel()[:size]


def _cascade(sections: list[_Section], u: Float1D) -> Float1D:
    """``u`` through the sections in turn, each started in the steady state of ``u``'s first sample."""
    level = float(u[0])
    for sec in sections:
        u = _run(sec, u, sec.steady * level)
        level *= sec.gain
    return u


def sosfiltfilt(sos: Float2D, x: Float1D, padlen: int) -> Float1D:
    """``x`` filtered forwards and backwards by ``sos``, extended by ``padlen`` samples of odd
    reflection at each end (``0 <= padlen < x.size``), as ``scipy.signal.sosfiltfilt``."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1 or not 0 <= padlen < x.size:
        raise ValueError(f"padlen={padlen!r} must lie in [0, {x.size}) for a 1-D signal of {x.size} samples")
    ext = x
    if padlen:
        ext = np.concatenate((2 * x[0] - x[padlen:0:-1], x, 2 * x[-1] - x[-2:-padlen - 2:-1]))
    rows = np.asarray(sos, dtype=np.float64)
    rows = rows / rows[:, 3:4]  # a0 = 1, as scipy's sections have it
    sections = [_section(b0, b1, b2, a1, a2) for b0, b1, b2, _, a1, a2 in rows]
    y = _cascade(sections, ext)
    y = _cascade(sections, y[::-1])[::-1]
    return np.ascontiguousarray(y[padlen:ext.size - padlen])

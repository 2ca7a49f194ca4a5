"""The 4-state longitudinal model (u, alpha, theta, q) solved per frequency: A(s) x = b de.

Rows (stability axes, level flight, gamma0 = 0)::

    (s - X_u) u - X_alpha alpha + g theta                 = 0
    -k Z_u u + A11 alpha - A12 q                          = b1      (the 2-state alpha row)
    s theta - q                                           = 0
    -k M_u u + A21 alpha + A22 q                          = b2      (the 2-state pitch row)

with k = k_phugoid scaling the speed's feedback into lift and moment: k = 0 leaves alpha and q
the 2-state model's (the speed still follows them), and their derivative with respect to k is
first order there (a switch on the u row's driving terms too would enter alpha and q as k^2, and
no test at k = 0 could see it). The Jacobian is dx = A^{-1} (db - dA x), all frequencies and
parameters in one batched solve.

A record's finite Fourier transform adds its transient, A^{-1} M (x(0) - x(T)) with M the coefficients
of s in A (``model.response.evaluate``'s ``transient`` and ``transient_ends``). The model is apart from
``response_two`` (whose terms are its alpha and q rows) because it is solved numerically per frequency
and carries the record transient, which the closed-form 2-state solve has no use for.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .response_basis import Response
from .response_two import TwoState, lift_derivatives, sensor_row

#: State order of the 4-state model: airspeed change, alpha, pitch attitude, pitch rate.
_U, _A, _TH, _Q = range(4)


def solve_four(t: TwoState, free: Sequence[str], gust: bool, transient: np.ndarray | None = None,
               ends: np.ndarray | None = None) -> Response:
    """The 4-state model's response (and gust response), its record transient where ``transient`` (the
    state changes x(0) - x(T), (4, n)) is given, and their Jacobians with respect to ``free``."""
    s = t.basis.s
    n = s.size
    A, b, Mm = _system(t)
    rhs = [b]
    if gust:  # the gust angle enters the alpha row as s alpha_g (the states are the air's alpha)
        bg = np.zeros((n, 4), dtype=complex)
        bg[:, _A] = s
        rhs.append(bg)
    if transient is not None:
        rhs += [Mm[:, :, j] for j in range(4)]
    X = np.linalg.solve(A, np.stack(rhs, axis=-1))  # (n, 4, n_rhs)
    x = X[:, :, 0]
    H = _out(t, x)
    G = _out(t, X[:, :, 1], gust_nz=True) if gust else None
    tr = tr_basis = xz = None
    if transient is not None:
        first = 1 + int(gust)
        unit = np.eye(4)[:, :, None] * np.ones(n)  # (state j, state, n)
        tr_basis = np.stack([_out_transient(t, X[:, :, first + j], unit[j], ends) for j in range(4)], axis=1)
        xz = np.einsum("nij,jn->ni", X[:, :, first:first + 4], transient)
        tr = _out_transient(t, xz, transient, ends)
    if not free:
        return Response(H=H, jacobian=None, free=(), gust=G, transient=tr, transient_basis=tr_basis)
    J, TJ = _jacobian(t, free, A, b, x, H, xz, transient, ends)
    return Response(H=H, jacobian=J, free=tuple(free), gust=G, transient=tr, transient_jacobian=TJ,
                    transient_basis=tr_basis)


def _system(t: TwoState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A (n, 4, 4), b (n, 4) and M (n, 4, 4), the coefficients of s in A (the record transient's input
    M (x(0) - x(T)))."""
    c, s, p = t.basis.constants, t.basis.s, t.p
    k1, k2, c2U = c["k1"], c["k2"], c["c_2U"]
    k, g, Zu = p["k_phugoid"], c["g"], c["Z_u"]
    n = s.size
    zero = np.zeros_like(s)
    A = np.zeros((n, 4, 4), dtype=complex)
    A[:, _U, _U], A[:, _U, _A], A[:, _U, _TH] = s - p["X_u"], -p["X_alpha"] + zero, g + zero
    A[:, _A, _U], A[:, _A, _A], A[:, _A, _Q] = -k * Zu + zero, t.A11, -t.A12 + zero
    A[:, _TH, _TH], A[:, _TH, _Q] = s, -1.0
    A[:, _Q, _U], A[:, _Q, _A], A[:, _Q, _Q] = -k * p["M_u"] + zero, t.A21, t.A22
    b = np.zeros((n, 4), dtype=complex)
    b[:, _A], b[:, _Q] = t.b1, t.b2
    Mm = np.zeros((n, 4, 4), dtype=complex)
    Mm[:, _U, _U] = Mm[:, _TH, _TH] = Mm[:, _Q, _Q] = 1.0
    Mm[:, _A, _A], Mm[:, _Q, _A] = 1.0 + k1 * p["CLadot"] * c2U, -k2 * p["Cmadot"] * c2U
    return A, b, Mm


def _out(t: TwoState, xx: np.ndarray, gust_nz: bool = False) -> np.ndarray:
    """The outputs of states ``xx`` (n, 4)."""
    return t.rows(xx[:, _A], xx[:, _Q], gust_nz=gust_nz, u=xx[:, _U], th=xx[:, _TH])


def _inv_s(s: np.ndarray) -> np.ndarray:
    return np.divide(1.0, s, out=np.zeros_like(s), where=s != 0)


def _out_transient(t: TwoState, xx: np.ndarray, dx: np.ndarray, ends: np.ndarray | None) -> np.ndarray:
    """The outputs of a transient; nz's alpha-dot and q-dot are the record's derivatives, which
    carry alpha(T) - alpha(0) and q(T) - q(0) beside s X (the finite Fourier transform of a derivative).
    Where ``ends`` is given, each output's change over the record per unit state change x(0) - x(T)
    comes off as the trim's line through the ends took it off."""
    c, outputs = t.basis.constants, list(t.outputs)
    nz_row = outputs.index("nz") if "nz" in outputs else -1
    xU = t.p["x_vane"] / c["U"]
    ends_of = {"alpha": (_A, 1.0), "q": (_Q, 1.0), "airspeed": (_U, 1.0), "theta": (_TH, 1.0), "nz": (_Q, -c["U"])}
    inv_s = _inv_s(t.basis.s)
    y = _out(t, xx)
    if nz_row >= 0:
        y[nz_row] = y[nz_row] - c["U"] * dx[_A] + c["x_acc"] * dx[_Q]
    if ends is not None:
        for i, o in enumerate(outputs):
            k, g = ends_of[o]
            change = g * dx[k] + (xU * dx[_Q] if o == "alpha" else 0.0)
            y[i] = y[i] - ends * change * inv_s
    return y


def _jacobian(t: TwoState, free: Sequence[str], A: np.ndarray, b: np.ndarray, x: np.ndarray, H: np.ndarray,
              xz: np.ndarray | None, transient: np.ndarray | None,
              ends: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
    """d(outputs) and d(transient outputs) (output, parameter, frequency): the sensors' rows directly, the
    structural parameters' through dx = A^{-1} (db - dA x) (and the transient's, dM dx(0..T) - dA xz)."""
    c, s, outputs = t.basis.constants, t.basis.s, t.outputs
    k1, k2, c2U = c["k1"], c["k2"], c["c_2U"]
    n = s.size
    inv_s = _inv_s(s)
    J = np.empty((len(outputs), len(free), n), dtype=complex)
    TJ = None if xz is None else np.empty_like(J)
    dCt = lift_derivatives(t)
    cols: list[np.ndarray] = []
    tr_cols: list[np.ndarray] = []
    where = []
    for j, name in enumerate(free):
        sensor = sensor_row(name, t, H, x[:, _Q])
        if sensor is not None:
            J[:, j] = sensor
            if TJ is not None and xz is not None:
                # the sensors filter the transient as the response; the record terms (nz's, the ends')
                # are the record's own and pass unfiltered
                TJ[:, j] = sensor_row(name, t, _out(t, xz), xz[:, _Q])
                if name == "x_vane" and ends is not None and transient is not None and "alpha" in outputs:
                    TJ[list(outputs).index("alpha"), j] -= ends * transient[_Q] / c["U"] * inv_s
            continue
        dA, db = _structural(t, name, b, dCt)
        cols.append(db - np.einsum("nij,nj->ni", dA, x))
        if xz is not None and transient is not None:
            dM = np.zeros((n, 4), dtype=complex)  # d(M) (x(0) - x(T)): only the alpha-dot terms move M
            if name == "CLadot":
                dM[:, _A] = k1 * c2U * transient[_A]
            elif name == "Cmadot":
                dM[:, _Q] = -k2 * c2U * transient[_A]
            tr_cols.append(dM - np.einsum("nij,nj->ni", dA, xz))
        where.append(j)
    if cols:
        dX = np.linalg.solve(A, np.stack(cols + tr_cols, axis=-1))  # (n, 4, n_structural (x 2))
        for i, j in enumerate(where):
            J[:, j] = _out(t, dX[:, :, i])
            if TJ is not None:
                TJ[:, j] = _out(t, dX[:, :, len(cols) + i])
    return J, TJ


def _structural(t: TwoState, name: str, b: np.ndarray,
                dCt: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """dA (n, 4, 4) and db (n, 4) of a parameter that is not a sensor's."""
    c, s, p = t.basis.constants, t.basis.s, t.p
    k1, k2, sig, lt_c, c2U = c["k1"], c["k2"], c["sigma"], c["lt_c"], c["c_2U"]
    n = s.size
    dA = np.zeros((n, 4, 4), dtype=complex)
    db = np.zeros((n, 4), dtype=complex)
    if name in dCt:
        dw, dt = dCt[name]
        dA[:, _A, _A], dA[:, _Q, _A] = k1 * (dw + sig * dt), k2 * lt_c * sig * dt
    elif name == "Cmq":
        dA[:, _Q, _Q] = -k2 * c2U
    elif name == "Cmadot":
        dA[:, _Q, _A] = -k2 * c2U * s
    elif name == "CLq":
        dA[:, _A, _Q] = k1 * c2U  # A's entry is -A12 = -(1 - k1 CLq c/2U)
    elif name == "CLadot":
        dA[:, _A, _A] = k1 * c2U * s
    elif name == "Cmde":
        db[:, _Q] = k2 * t.delay
    elif name == "CLde":
        db[:, _A] = -k1 * t.delay
    elif name == "tau_de":
        db = -s[:, None] * b
    elif name == "k_phugoid":
        dA[:, _A, _U], dA[:, _Q, _U] = -c["Z_u"], -p["M_u"]
    elif name == "X_u":
        dA[:, _U, _U] = -1.0
    elif name == "X_alpha":
        dA[:, _U, _A] = -1.0
    elif name == "M_u":
        dA[:, _Q, _U] = -p["k_phugoid"]
    else:  # ``evaluate`` has checked the names
        raise KeyError(f"the 4-state model cannot differentiate with respect to {name!r}")
    return dA, db

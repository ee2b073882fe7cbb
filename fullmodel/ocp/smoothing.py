"""The objective's smoothing terms: what makes the optimal controls ones a driver could apply.

Owns: the control-rate penalty (weight times the integral over time of the squared control
rates, each over its reference rate) and fastest-lap's arc-length regularisation (weights times
the integral of (du/ds)^2 ds). Touches the problem's weights and scales and the
transcription's order of points; returns CasADi expressions, zero when unweighted.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def _closing(tr, A):
    """The column that closes a sequence: node 0 of a closed lap, node N of an open one."""
    return A[:, 0] if tr.closed else A[:, tr.N]


def control_rate_penalty(tr, U, UM, DT, DTM):
    """weight * integral of (du/dt / reference rate)^2 dt summed over the controls, on the
    controls in the order the car meets them (node, midpoint, node, ...) with the time of
    each piece; 0 when the weight is 0."""
    ocp = tr.ocp
    weight = ocp.control_rate_weight
    if weight == 0:
        return ca.MX(0.0)
    seq, ds = tr.interleave(U, UM)
    dts, _ = tr.interleave(DT, DTM)
    seq = ca.horzcat(seq, _closing(tr, U))
    dts = ca.horzcat(dts, _closing(tr, DT))
    n_pieces = seq.shape[1] - 1
    tau = 0.5 * (dts[:, :n_pieces] + dts[:, 1:]) * ca.DM(ds).T  # time of each piece [s]
    ref = np.array([ocp.control_rate_ref[n] for n in ocp.control_names])
    step = (seq[:, 1:] - seq[:, :n_pieces]) * ca.repmat(ca.DM(ocp.us / ref), 1, n_pieces)
    # (step / tau)^2 * tau: the squared rate in units of the reference rate, times the time
    return weight * ca.sum2(ca.sum1(step * step) / tau)


def arc_length_penalty(tr, U, UM):
    """fastest-lap's control regularisation: sum over the controls of w * integral of
    (du/ds)^2 ds, on the controls in the order the car meets them, in the peer's units:
    ``steer`` as the road-wheel angle [rad] (the input over the steering ratio), ``pedal``
    (engine car) throttle - brake / full brake demand in [-1, 1] (its signed throttle),
    any other control in its own unit; 0 when no weight is given."""
    ocp = tr.ocp
    if not ocp.arc_length_weights:
        return ca.MX(0.0)
    seq, ds = tr.interleave(U, UM)
    seq = ca.horzcat(seq, _closing(tr, U))
    seq = seq * ca.repmat(ca.DM(ocp.us), 1, seq.shape[1])  # physical units
    names = list(ocp.control_names)
    total = ca.MX(0.0)
    for name, weight in ocp.arc_length_weights.items():
        if name == "pedal" and "pedal" not in names:
            full = ocp.model.full_brake_demand()
            row = seq[names.index("throttle"), :] - seq[names.index("brake"), :] / full
        elif name == "steer":
            row = seq[names.index("steer"), :] / ocp.model.steering_ratio
        else:
            row = seq[names.index(name), :]
        step = row[:, 1:] - row[:, :-1]
        total += weight * ca.sum2(step * step / ca.DM(ds).T)
    return total

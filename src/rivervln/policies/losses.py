"""The training objective, eq. (7):  L = L_Δ + 0.5 L_W + 2 L_exec + L_straight + 0.25 L_relation + L_stop.

Position errors use Smooth-L1 (β = 1); heading errors the circular distance |atan2(sin e, cos e)|.
Component weights (x, y, ψ): (1, 3, 12) on the increments, (1, 3, 8) on the accumulated waypoints,
(1, 4, 16) on W3, the execution anchor. The paper leaves the three auxiliaries loosely defined; ours:

- L_straight (near-straight motion): on samples whose six true increments are near-straight
  (|Δy| < 5 cm and |Δψ| < 2° each), Smooth-L1 on the predicted Δy and circular error of Δψ towards 0.
- L_relation (target alignment): on samples whose active target is visible in an approach or pass
  phase, the circular error between the predicted and the true bearing of W3 (atan2(y3, x3)), so the
  anchor points where the expert's path goes relative to the target.
- L_stop (stopping): on samples in a stop phase, Smooth-L1 between the predicted and the true path
  length of the six increments (a stopping vessel must not plan to run on).

Each auxiliary is the mean over its qualifying samples (0 when there are none).
"""

from __future__ import annotations

import math

import torch
from torch.nn import functional as F

from rivervln.geometry import accumulate_increments
from rivervln.tasks.plan import PHASES, Phase

W_DELTA = (1.0, 3.0, 12.0)
W_WAYPOINT = (1.0, 3.0, 8.0)
W_EXEC = (1.0, 4.0, 16.0)
LAMBDA = {"delta": 1.0, "waypoint": 0.5, "exec": 2.0, "straight": 1.0, "relation": 0.25, "stop": 1.0}
STRAIGHT_DY, STRAIGHT_DYAW = 0.05, math.radians(2.0)
ALIGN_PHASES = (PHASES.index(Phase.APPROACH), PHASES.index(Phase.PASS))
STOP_PHASES = tuple(i for i, p in enumerate(Phase) if p.is_terminal)
EXEC_INDEX = 2  # W3


def circular(e: torch.Tensor) -> torch.Tensor:
    return torch.atan2(torch.sin(e), torch.cos(e)).abs()


def pose_error(pred: torch.Tensor, true: torch.Tensor, weights) -> torch.Tensor:
    """Weighted per-sample error of poses (..., 3): mean over all but the batch dimension."""
    wx, wy, wpsi = weights
    e = (wx * F.smooth_l1_loss(pred[..., 0], true[..., 0], reduction="none", beta=1.0)
         + wy * F.smooth_l1_loss(pred[..., 1], true[..., 1], reduction="none", beta=1.0)
         + wpsi * circular(pred[..., 2] - true[..., 2]))
    return e.reshape(e.shape[0], -1).mean(1)


def _masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    m = mask.to(values.dtype)
    return (values * m).sum() / m.sum().clamp(min=1.0)


def trajectory_loss(pred: torch.Tensor, true: torch.Tensor, phase: torch.Tensor,
                    target_visible: torch.Tensor) -> dict[str, torch.Tensor]:
    """All terms and the total for predicted and true increments (B, 6, 3), the true phase (B,)
    (an index into PHASES) and whether the active target is visible (B,)."""
    wp_pred, wp_true = accumulate_increments(pred, torch), accumulate_increments(true, torch)
    terms = {
        "delta": pose_error(pred, true, W_DELTA).mean(),
        "waypoint": pose_error(wp_pred, wp_true, W_WAYPOINT).mean(),
        "exec": pose_error(wp_pred[:, EXEC_INDEX], wp_true[:, EXEC_INDEX], W_EXEC).mean(),
    }
    straight = (true[..., 1].abs() < STRAIGHT_DY).all(1) & (true[..., 2].abs() < STRAIGHT_DYAW).all(1)
    lateral = F.smooth_l1_loss(pred[..., 1], torch.zeros_like(pred[..., 1]), reduction="none").mean(1) + \
        circular(pred[..., 2]).mean(1)
    terms["straight"] = _masked_mean(lateral, straight)
    aligned = target_visible.bool() & torch.isin(phase, torch.tensor(ALIGN_PHASES, device=phase.device))
    bearing = circular(torch.atan2(wp_pred[:, EXEC_INDEX, 1], wp_pred[:, EXEC_INDEX, 0])
                       - torch.atan2(wp_true[:, EXEC_INDEX, 1], wp_true[:, EXEC_INDEX, 0]))
    terms["relation"] = _masked_mean(bearing, aligned)
    stopping = torch.isin(phase, torch.tensor(STOP_PHASES, device=phase.device))
    length = F.smooth_l1_loss(torch.hypot(pred[..., 0], pred[..., 1]).sum(1),
                              torch.hypot(true[..., 0], true[..., 1]).sum(1), reduction="none")
    terms["stop"] = _masked_mean(length, stopping)
    terms["total"] = sum(LAMBDA[k] * v for k, v in terms.items())
    return terms

"""The training loss, equations (7)-(9): 100 x L1 on local quaternions + 1 x FK loss.

The FK loss is L1 on global positions (cm) plus L1 on global quaternions, computed by
forward kinematics on the LaFAN1 skeleton. Added (documented in the model card): L1 on
the root velocity, weight 1, which trains the velocity head the paper decodes. All terms
average over the unknown frames only (keys are replaced by the input at inference).

``relative`` (a choice beyond the paper): each window's loss is divided by the same loss of
the window's own input filling (SLERP or cubic), so the network is trained on its ratio to
the interpolation it corrects: a 5-frame gap, where the interpolation is nearly right, counts
as much as a 60-frame one, and a correction that makes a short gap worse costs what it
should. The floor of the divisor (a tenth of the batch's mean) keeps a window the
interpolation fills almost exactly (a held pose) from dominating.
"""

from __future__ import annotations

import torch

from tweenkit.core.clip import forward_kinematics

ALPHA_R, ALPHA_FK, ALPHA_V = 100.0, 1.0, 1.0
RELATIVE_FLOOR = 0.1


def align_signs(target: torch.Tensor, reference: torch.Tensor) -> torch.Tensor:
    """Flip target quaternions into the reference's hemisphere (q and -q are one rotation)."""
    return torch.where((target * reference).sum(-1, keepdim=True) < 0, -target, target)


def window_losses(pred_q, pred_p, pred_v, gt_q, gt_p, gt_v, unknown, offsets, parents, joints=None) -> tuple[torch.Tensor, dict]:
    """Each window's loss (B,), and the batch's mean terms; shapes as :func:`twtr_loss`."""
    gt_q = align_signs(gt_q, pred_q.detach())
    w = unknown.to(pred_q.dtype)
    n = w.sum(1).clamp_min(1.0)
    jw = None if joints is None else joints.to(pred_q.dtype)[:, None, :]  # (B, 1, J)

    def masked_l1(a, b):
        err = (a - b).abs()
        if jw is not None and err.dim() == 4:  # per joint: only the joints the window's rig has
            per_frame = (err.mean(-1) * jw).sum(-1) / jw.sum(-1).clamp_min(1.0)
        else:
            per_frame = err.flatten(2).mean(-1)
        return (per_frame * w).sum(1) / n

    def positions(q, p):
        J = q.shape[2]
        local = offsets.to(q.dtype).expand(*q.shape[:2], J, 3).clone()
        local[:, :, 0] = p
        return forward_kinematics(q, local, parents)

    pg_q, pg_p = positions(pred_q, pred_p)
    gg_q, gg_p = positions(gt_q, gt_p)
    rec = masked_l1(pred_q, gt_q)
    fk = masked_l1(pg_p, gg_p) + masked_l1(pg_q, align_signs(gg_q, pg_q.detach()))
    vel = masked_l1(pred_v, gt_v)
    total = ALPHA_R * rec + ALPHA_FK * fk + ALPHA_V * vel
    return total, {"rec": float(rec.mean().detach()), "fk": float(fk.mean().detach()), "vel": float(vel.mean().detach())}


def twtr_loss(
    pred_q, pred_p, pred_v, gt_q, gt_p, gt_v, unknown, offsets, parents, baseline=None, joints=None
) -> tuple[torch.Tensor, dict]:
    """pred/gt q (B, T, J, 4), p/v (B, T, 3); unknown (B, T) bool; offsets (J, 3) cm.
    ``baseline``: the input filling (q, p, v): the loss becomes the mean ratio to its loss.
    ``joints`` (B, J) bool: the joints each window's rig has; the others count for nothing."""
    per_window, parts = window_losses(pred_q, pred_p, pred_v, gt_q, gt_p, gt_v, unknown, offsets, parents, joints)
    if baseline is None:
        weights = unknown.sum(1).to(per_window.dtype)  # every unknown frame counts once, as the paper's mean
        return (per_window * weights).sum() / weights.sum().clamp_min(1.0), parts
    with torch.no_grad():
        base, _ = window_losses(*baseline, gt_q, gt_p, gt_v, unknown, offsets, parents, joints)
        base = base.clamp_min(RELATIVE_FLOOR * base.mean())
    parts["baseline"] = float(base.mean())
    return (per_window / base).mean(), parts

"""tweenkit's metrics against the LaFAN1 benchmark's definitions, written out here independently."""

import numpy as np

from tweenkit.core import metrics

rng = np.random.default_rng(3)


def reference_npss(gt_seq, pred_seq):
    """Harvey et al.'s fast_npss, as in the LaFAN1 benchmark code: (N, T, D) arrays."""
    gt_fourier_coeffs = np.real(np.fft.fft(gt_seq, axis=1))
    pred_fourier_coeffs = np.real(np.fft.fft(pred_seq, axis=1))
    gt_power = np.square(gt_fourier_coeffs)
    pred_power = np.square(pred_fourier_coeffs)
    gt_total_power = np.sum(gt_power, axis=1)
    pred_total_power = np.sum(pred_power, axis=1)
    gt_norm_power = gt_power / gt_total_power[:, np.newaxis, :]
    pred_norm_power = pred_power / pred_total_power[:, np.newaxis, :]
    cdf_gt_power = np.cumsum(gt_norm_power, axis=1)
    cdf_pred_power = np.cumsum(pred_norm_power, axis=1)
    emd = np.linalg.norm((cdf_pred_power - cdf_gt_power), ord=1, axis=1)
    return np.average(emd, weights=gt_total_power)


def test_l2q_l2p_npss_match_the_reference_definitions():
    N, T, J = 7, 15, 22
    gt_q = rng.normal(size=(N, T, J, 4))
    gt_q /= np.linalg.norm(gt_q, axis=-1, keepdims=True)
    pr_q = gt_q + 0.05 * rng.normal(size=gt_q.shape)
    pr_q /= np.linalg.norm(pr_q, axis=-1, keepdims=True)
    gt_x = rng.normal(size=(N, T, J, 3)) * 30
    pr_x = gt_x + rng.normal(size=gt_x.shape)
    mean, std = rng.normal(size=(J, 3)), rng.uniform(5, 20, size=(J, 3))

    ref_l2q = np.mean(np.sqrt(np.sum((pr_q - gt_q) ** 2.0, axis=(2, 3))))
    # The benchmark's layout: (N, J*3, T), statistics (1, J*3, 1).
    to_bench = lambda x: x.reshape(N, T, J * 3).transpose(0, 2, 1)  # noqa: E731
    m, s = mean.reshape(1, J * 3, 1), std.reshape(1, J * 3, 1)
    ref_l2p = np.mean(np.sqrt(np.sum(((to_bench(pr_x) - m) / s - (to_bench(gt_x) - m) / s) ** 2.0, axis=1)))
    ref_npss = reference_npss(gt_q.reshape(N, T, -1), pr_q.reshape(N, T, -1))

    stats = metrics.PositionStats(mean, std)
    assert abs(metrics.l2q(gt_q, pr_q) - ref_l2q) < 1e-6
    assert abs(metrics.l2p(gt_x, pr_x, stats) - ref_l2p) < 1e-6
    assert abs(metrics.npss(gt_q, pr_q) - ref_npss) < 1e-6
    # Ragged runs of equal length reduce to the same number.
    pool = metrics.NpssPool()
    for g, p in zip(gt_q, pr_q):
        pool.add(g, p)
    assert abs(pool.value() - ref_npss) < 1e-6


def test_perfect_prediction_scores_zero():
    q = rng.normal(size=(2, 5, 3, 4))
    x = rng.normal(size=(2, 5, 3, 3))
    assert metrics.l2q(q, q) == 0 and metrics.l2p(x, x, metrics.PositionStats.of(x)) == 0 and metrics.npss(q, q) == 0


def test_foot_sliding_sees_a_sliding_foot():
    T = 30
    pos = np.zeros((T, 2, 3))
    pos[:, 1, 0] = np.arange(T) * 0.5  # a foot on the ground moving 0.5 per frame
    assert abs(metrics.foot_sliding(pos, [1], height=100.0) - 0.5) < 1e-9
    pos[:, 1, 0] = 0
    assert metrics.foot_sliding(pos, [1], height=100.0) == 0

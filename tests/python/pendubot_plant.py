"""A Python Pendubot (model (1) with the Coriolis matrix of ERRATA.md, RK4 with 4
sub-steps per 1 ms sample, the paper's disturbance pulses on joint 2) driving the
ADRC service through adrc_zenoh_client: the paper's experiment outside Rust."""

import math
import time

M1, L1, I1, M2, L2, I2, G = 1.64, 0.33, 0.0481, 0.141, 0.55, 0.0036, 9.81
LC1, LC2 = L1 / 2.0, L2 / 2.0
B1 = M1 * LC1 * LC1 + M2 * L1 * L1 + I1
B2 = M2 * LC2 * LC2 + I2
B3 = M2 * L1 * LC2
B4 = M1 * LC1 + M2 * L1
B5 = M2 * LC2
PULSES = [(22.0, 0.2, 0.05), (30.0, 0.2, -0.05)]  # start [s], duration [s], torque [N m]
TS = 1e-3
SUBSTEPS = 4


def derivative(x, tau1, tau2):
    t1, t2, w1, w2 = x
    s2, c2 = math.sin(t2), math.cos(t2)
    c1 = math.cos(t1)
    c12 = math.cos(t1 + t2)
    m11 = B1 + B2 + 2.0 * B3 * c2
    m12 = B2 + B3 * c2
    m22 = B2
    h = B3 * s2
    cq1 = -h * w2 * w1 - h * (w1 + w2) * w2
    cq2 = h * w1 * w1
    g1 = B4 * G * c1 + B5 * G * c12
    g2 = B5 * G * c12
    r1 = tau1 - cq1 - g1
    r2 = tau2 - cq2 - g2
    det = m11 * m22 - m12 * m12
    return (w1, w2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det)


def rk4(x, tau1, tau2, h=TS, substeps=SUBSTEPS):
    dt = h / substeps
    for _ in range(substeps):
        k1 = derivative(x, tau1, tau2)
        k2 = derivative([x[i] + 0.5 * dt * k1[i] for i in range(4)], tau1, tau2)
        k3 = derivative([x[i] + 0.5 * dt * k2[i] for i in range(4)], tau1, tau2)
        k4 = derivative([x[i] + dt * k3[i] for i in range(4)], tau1, tau2)
        x = [x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(4)]
    return x


def disturbance(t):
    return sum(tau for start, dur, tau in PULSES if start <= t < start + dur)


def run_experiment(client, duration=50.0, onset=22.0):
    """Runs the experiment against `client` (reset first); returns metrics.json's keys."""
    client.reset()
    x = [math.pi / 2.0, 0.0, 0.0, 0.0]
    steps = round(duration / TS)
    max_e = max_e_before = sum_sq = max_tau = 0.0
    th1 = [math.inf, -math.inf]
    th2 = [math.inf, -math.inf]
    started = time.perf_counter()
    for k in range(steps):
        t = k * TS
        theta1, theta2 = x[0], x[1]
        r = client.step(k, t, theta1, theta2)
        e = abs(r.tracking_error)
        max_e = max(max_e, e)
        if t < onset:
            max_e_before = max(max_e_before, e)
        sum_sq += r.tracking_error * r.tracking_error
        max_tau = max(max_tau, abs(r.tau1))
        th1 = [min(th1[0], theta1), max(th1[1], theta1)]
        th2 = [min(th2[0], theta2), max(th2[1], theta2)]
        x = rk4(x, r.tau1, disturbance(t))
    return {
        "max_abs_tracking_error": max_e,
        "max_abs_tracking_error_before_disturbance": max_e_before,
        "rms_tracking_error": math.sqrt(sum_sq / steps),
        "max_abs_torque": max_tau,
        "theta1_range": th1,
        "theta2_range": th2,
        "steps": steps,
        "wall_time_s": time.perf_counter() - started,
    }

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


# --- A real-time rig over protocol v2 (docs/PROTOCOL.md §8) --------------------


class RigStopped(Exception):
    """run_rig stopped before the end: too many deadline misses in a row, or a
    refused step. `result` is the partial result (run_rig's dict), `status` the
    refused step's status (None for misses)."""

    def __init__(self, message, result, status=None):
        super().__init__(message)
        self.result = result
        self.status = status


# How long before a sample's start run_rig stops sleeping and spins (time.sleep
# overshoots by tens of microseconds, more on a loaded VM).
RIG_SPIN_S = 300e-6


def _wait_until(when):
    while True:
        left = when - time.monotonic()
        if left <= 0.0:
            return
        if left > RIG_SPIN_S:
            time.sleep(left - RIG_SPIN_S)


def _percentile_us(sorted_s, q):
    """Nearest-rank percentile of sorted seconds, in microseconds (None if empty)."""
    if not sorted_s:
        return None
    rank = max(1, math.ceil(q * len(sorted_s)))
    return sorted_s[rank - 1] * 1e6


def run_rig(
    client,
    sample_time=TS,
    duration=50.0,
    deadline_fraction=0.8,
    on_miss="hold",
    max_consecutive_misses=20,
    params=None,
):
    """The paper's experiment as a rig runs it: the Python plant advances in
    wall-clock real time, one sample per `sample_time`, whether or not the reply
    came. `client` is an adrc_zenoh_client.AdrcZenohClientV2; run_rig resets it
    (restarting its own session if it holds one; `params` is the JSON object of
    §2.3, `controller.sample_time` is set to `sample_time` when it is not 1 ms).

    At the start of sample k the rig measures θ1, θ2 and sends step k with the
    torque it applied over sample k - 1. The reply must arrive by
    deadline_fraction × sample_time after the sample's start; else the fallback
    (`on_miss`: "hold" the last applied torque, or "zero") is applied over the
    sample and counted as a deadline miss. After `max_consecutive_misses` misses
    in a row, or on a refused step, it applies zero and raises RigStopped with the
    partial result.

    Returns a dict: steps, deadline_misses, max_consecutive_misses (the longest
    run of misses seen), fallback_steps (samples that did not apply a reply's
    torque), late_starts (samples that began after their slot), rtt_p50_us,
    rtt_p99_us, rtt_max_us (send to arrival, of the replies received in time;
    None without one), rows: (t, theta1, theta2, tau1 applied, applied) per
    sample, `applied` True when tau1 is the reply's."""
    if on_miss not in ("hold", "zero"):
        raise ValueError(f"on_miss is 'hold' or 'zero', not {on_miss!r}")
    if not 0.0 < deadline_fraction <= 1.0:
        raise ValueError(f"deadline_fraction in (0, 1], not {deadline_fraction}")
    if max_consecutive_misses < 1:
        raise ValueError("max_consecutive_misses >= 1")
    params = dict(params or {})
    if sample_time != TS:
        controller = dict(params.get("controller", {}))
        controller.setdefault("sample_time", sample_time)
        params["controller"] = controller
    client.reset(params or None, session=client.session_id)

    steps = round(duration / sample_time)
    x = [math.pi / 2.0, 0.0, 0.0, 0.0]
    applied_tau = 0.0  # over the previous sample; ignored at k = 0
    rows = []
    rtts = []
    misses = run = longest = fallbacks = late_starts = 0

    def result():
        ordered = sorted(rtts)
        return {
            "steps": len(rows),
            "deadline_misses": misses,
            "max_consecutive_misses": longest,
            "fallback_steps": fallbacks,
            "late_starts": late_starts,
            "rtt_p50_us": _percentile_us(ordered, 0.50),
            "rtt_p99_us": _percentile_us(ordered, 0.99),
            "rtt_max_us": ordered[-1] * 1e6 if ordered else None,
            "rows": rows,
        }

    start = time.monotonic() + 0.01
    for k in range(steps):
        slot = start + k * sample_time
        if time.monotonic() > slot:
            late_starts += 1
        else:
            _wait_until(slot)
        t = k * sample_time
        theta1, theta2 = x[0], x[1]
        sent = time.monotonic()
        client.send_step(k, t, theta1, theta2, applied_tau)
        reply = client.receive_step(k, slot + deadline_fraction * sample_time)
        if reply is not None and reply.status == 0:
            rtts.append(client.last_arrival - sent)
            tau, applied, run = reply.tau1, True, 0
        elif reply is not None:
            rows.append((t, theta1, theta2, 0.0, False))
            fallbacks += 1
            from adrc_zenoh_client import STATUS

            name = STATUS.get(reply.status, "unknown")
            raise RigStopped(f"step {k} refused: {name} ({reply.status}); applied zero and stopped", result(), reply.status)
        else:
            misses += 1
            run += 1
            longest = max(longest, run)
            fallbacks += 1
            applied = False
            tau = applied_tau if on_miss == "hold" else 0.0
            if run >= max_consecutive_misses:
                rows.append((t, theta1, theta2, 0.0, False))
                raise RigStopped(
                    f"{run} deadline misses in a row (deadline {deadline_fraction * sample_time * 1e6:.0f} us) "
                    f"at step {k}: applied zero and stopped",
                    result(),
                )
        rows.append((t, theta1, theta2, tau, applied))
        x = rk4(x, tau, disturbance(t), h=sample_time)
        applied_tau = tau
    return result()

# Every QP of AUV 1 fails in periods 60-69 (30-35 s), and of AUV 3 in period 100: the
# controllers fall back to their shifted previous plans; qp_status = 0 and
# metrics.qp_fallbacks count them.
name: fault-qp-failure
duration: 120.0
faults:
  numerical:
    fail_qp_at:
      - {auv: 1, period: 60}
      - {auv: 1, period: 61}
      - {auv: 1, period: 62}
      - {auv: 1, period: 63}
      - {auv: 1, period: 64}
      - {auv: 1, period: 65}
      - {auv: 1, period: 66}
      - {auv: 1, period: 67}
      - {auv: 1, period: 68}
      - {auv: 1, period: 69}
      - {auv: 3, period: 100}

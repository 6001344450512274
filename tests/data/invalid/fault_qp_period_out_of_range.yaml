# a QP failure in a period the run does not have
name: fault-qp-period
duration: 10.0
faults:
  numerical:
    fail_qp_at: [{auv: 1, period: 20}]

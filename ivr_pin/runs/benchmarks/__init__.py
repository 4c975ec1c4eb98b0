"""Speed benchmarks, each against its baseline measured in the same process.

``ivr-pin bench`` runs them all (:mod:`ivr_pin.runs.benchmarks.suite`) and prints one table; each
module also runs on its own: ``python -m ivr_pin.runs.benchmarks.control`` and so on.

- :mod:`~ivr_pin.runs.benchmarks.kinematics`: ArmModel's p(q), J(q) against raw Pinocchio and the
  hand-written numpy K(q), J(q);
- :mod:`~ivr_pin.runs.benchmarks.control`: the controller's step on Pinocchio against the same
  on the hand-written J(q);
- :mod:`~ivr_pin.runs.benchmarks.arm_box`: the arm–box signed distance (ArmBoxClearance)
  against Pinocchio's ``computeDistances`` over the same GeometryModel;
- :mod:`~ivr_pin.runs.benchmarks.nullspace`: the projector and the persistent-OSQP QPs against pink
  (daqp, OSQP) and qpsolvers' OSQP and daqp on the same problems;
- :mod:`~ivr_pin.runs.benchmarks.world`: rendering, physics and the real-time factor;
- :mod:`~ivr_pin.runs.benchmarks.vision`: perception per frame pair, by stage, with regions of
  interest against whole frames.

Times are medians, never asserted in tests: these machines are shared and noisy.
"""

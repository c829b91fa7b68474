"""The benchmarks behind ``quadshield bench <mode>``; ``import quadshield`` does not load them.

- ``matrix`` (:mod:`quadshield.bench.matrix`, the default): policies × shield off/on × scenarios
  × seeds on the Rust batch, with the safety, tracking and speed columns of :data:`COLUMNS`;
- ``throughput`` (:mod:`quadshield.bench.throughput`): environment steps per second against
  Gymnasium's ``SyncVectorEnv`` over a plain-NumPy twin of the environment
  (:mod:`quadshield.bench.numpy_env`);
- ``shield`` (:mod:`quadshield.bench.shield`): the shield's cost per vehicle-step, the dense
  solver against Clarabel, shielded against unshielded throughput, a 1 M-step safety run;
- ``mpc`` (:mod:`quadshield.bench.mpc`): the MPC's time per step against OSQP on the same QPs,
  and batched throughput;
- ``airspace`` (:mod:`quadshield.bench.airspace`): the step of shared airspaces of K vehicles
  against the same vehicles flying alone.

Every figure quoted in ``docs/benchmarks.md`` names the command that measured it.
"""

from quadshield.bench.matrix import COLUMNS, format_table, make_policy, run_matrix, run_one

__all__ = ["COLUMNS", "format_table", "make_policy", "run_matrix", "run_one"]

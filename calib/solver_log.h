// Ceres logs through glog to stderr (per-iteration lines, "Residual and Jacobian evaluation failed"): noise
// to a lab user, whose failures camrig reports itself from the solver summary. Off unless --verbose.
#pragma once

namespace camrig::calib {

void SetSolverLogging(bool verbose);

}  // namespace camrig::calib

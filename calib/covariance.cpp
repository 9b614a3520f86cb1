#include "calib/covariance.h"

#include <ceres/covariance.h>
#include <ceres/problem.h>

#include <string>
#include <utility>

namespace camrig::calib {

Expected<double> ResidualVariance(ceres::Problem& problem) {
  double cost = 0;  // Ceres' cost is ½ Σr²
  ceres::Problem::EvaluateOptions options;
  if (!problem.Evaluate(options, &cost, nullptr, nullptr, nullptr)) {
    return Error(Errc::kInternal, "covariance: could not evaluate the residuals");
  }
  int free_parameters = 0;
  std::vector<double*> blocks;
  problem.GetParameterBlocks(&blocks);
  for (double* block : blocks) {
    if (!problem.IsParameterBlockConstant(block)) free_parameters += problem.ParameterBlockTangentSize(block);
  }
  const int dof = problem.NumResiduals() - free_parameters;
  if (dof <= 0) {
    return Error(Errc::kInvalidArgument, "covariance: " + std::to_string(problem.NumResiduals()) +
                                             " residuals do not over-determine " +
                                             std::to_string(free_parameters) + " parameters");
  }
  return 2.0 * cost / dof;
}

Expected<Eigen::MatrixXd> ScaledCovariance(ceres::Problem& problem,
                                           const std::vector<ParameterBlockRef>& blocks,
                                           double residual_variance) {
  ceres::Covariance::Options options;
  options.algorithm_type = ceres::DENSE_SVD;  // small problems; SVD reports rank deficiency reliably
  options.null_space_rank = 0;
  options.min_reciprocal_condition_number = 1e-14;
  ceres::Covariance covariance(options);
  std::vector<std::pair<const double*, const double*>> pairs;
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    for (std::size_t j = i; j < blocks.size(); ++j) pairs.emplace_back(blocks[i].values, blocks[j].values);
  }
  if (!covariance.Compute(pairs, &problem)) {
    return Error(Errc::kInvalidArgument,
                 "covariance: the Jacobian is rank deficient (the views do not determine every parameter)");
  }
  int total = 0;
  std::vector<int> offsets;
  for (const auto& block : blocks) {
    offsets.push_back(total);
    total += block.size;
  }
  Eigen::MatrixXd out(total, total);
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    for (std::size_t j = i; j < blocks.size(); ++j) {
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> part(blocks[i].size,
                                                                                  blocks[j].size);
      if (!covariance.GetCovarianceBlock(blocks[i].values, blocks[j].values, part.data())) {
        return Error(Errc::kInternal, "covariance: block not computed");
      }
      out.block(offsets[i], offsets[j], blocks[i].size, blocks[j].size) = part;
      out.block(offsets[j], offsets[i], blocks[j].size, blocks[i].size) = part.transpose();
    }
  }
  return Eigen::MatrixXd(out * residual_variance);
}

}  // namespace camrig::calib

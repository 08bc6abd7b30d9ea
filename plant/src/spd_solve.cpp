#include "consensus/plant/spd_solve.hpp"

namespace consensus::plant {

template bool solve_spd_in_place<Eigen::Dynamic>(ArmSizes<Eigen::Dynamic>::MatrixOut,
                                                 const ArmSizes<Eigen::Dynamic>::VectorIn&,
                                                 ArmSizes<Eigen::Dynamic>::VectorOut);

}  // namespace consensus::plant

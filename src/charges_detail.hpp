// Internal: the charged structure shared by the Coulomb and the BEM potentials.
#pragma once

#include <molmra/electrostatics.hpp>
#include <vector>

namespace molmra::detail {

/// The structure whose atoms carry the charges @p q: @p structure itself for file charges
/// (PQR), or, for PARSE charges with @p polar_hydrogens, add_polar_hydrogens() of it; @p q
/// from structure_charges(). Logs the charge summary (Info) and missing PQR hydrogens
/// (Warning) through @p log. Throws as structure_charges().
Structure charged_structure(const Structure& structure, const ChargeOptions& options,
                            bool polar_hydrogens, const Logger& log, std::vector<double>& q);

}  // namespace molmra::detail

// Internal pieces of the structure reader shared by structure.cpp, structure_gemmi.cpp and
// structure_pqr.cpp: the raw atom records of a file before selection.
#pragma once

#include <cmath>
#include <cstddef>
#include <molmra/mesh.hpp>
#include <string>
#include <string_view>
#include <vector>

namespace molmra::detail {

/// One ATOM/HETATM record as read, before selection and radii.
struct RawAtom {
    Vec3 position = Vec3::Zero();
    double occupancy = 1.0;
    double charge = NAN;  ///< PQR only
    double radius = NAN;  ///< PQR only
    int serial = 0;
    int residue_number = 0;
    char insertion_code = ' ';
    char altloc = ' ';
    bool hetatm = false;
    std::string chain, residue_name, atom_name, element;  ///< element upper case, may be ""
    std::size_t line = 0;                                 ///< line in the file, 0 if unknown
};

/// One model of a file.
struct RawModel {
    int number = 1;
    std::vector<RawAtom> atoms;
};

/// PDB (@p cif false) or mmCIF text @p bytes through gemmi. Throws IoError naming @p path
/// for malformed input. An mmCIF file whose atoms gemmi reads only from the atom categories
/// alone (another category malformed) is read so, and @p repair (if given) says so.
std::vector<RawModel> read_with_gemmi(const std::string& path, const std::string& bytes, bool cif,
                                      std::string* repair = nullptr);

/// True for the 20 standard amino acids and the Amber/CHARMM names of their protonation
/// states (HID, HIE, HIP, HSD, HSE, HSP, HSH, ASH, GLH, LYN, ARN, CYX, CYM); @p name as
/// written in the file (upper case, no padding).
bool is_standard_amino_acid(std::string_view name);

/// PQR text: whitespace-separated fields. Throws IoError naming @p path and the line.
/// @p fused (if given) counts the records whose chain letter is glued to the residue number
/// ("A0"), read as chain and number.
std::vector<RawModel> read_pqr_text(const std::string& path, std::string_view bytes,
                                    std::size_t* fused = nullptr);

/// Checks every ATOM/HETATM line of PDB text: long enough and with numeric coordinates in
/// columns 31-54. Throws IoError naming @p path and the line.
void check_pdb_records(const std::string& path, std::string_view bytes);

/// A copy of PDB text @p bytes whose ATOM/HETATM records with something other than a charge
/// in columns 79-80 (old-format files keep a serial number in columns 73-80) have these
/// columns blanked; "" if there is none. @p count: how many, @p first_line and
/// @p first_field: the first of them.
std::string blank_invalid_pdb_charges(std::string_view bytes, std::size_t* count,
                                      std::size_t* first_line, std::string* first_field);
/// The element of an atom from its name when the file has none (PQR): "1HB" -> "H",
/// " CA " -> "C"; residue == name for one-atom ions ("ZN", "CL"), see ion_from_name().
std::string element_from_name(const std::string& atom_name, const std::string& residue_name);
/// The ion of a single-atom residue named as it (atom and residue names equal, spaces and
/// case aside): "CA" in "CA" -> "CA", CHARMM's "CLA" -> "CL", "IOD" -> "I"; "" otherwise.
std::string ion_from_name(const std::string& atom_name, const std::string& residue_name);

}  // namespace molmra::detail

/// @file structure.hpp
/// @brief Macromolecular structures: reading PDB, mmCIF and PQR files (plain or .gz; PDB and
/// mmCIF through gemmi, PQR with our own parser), atom selection as FreeSASA does it, and
/// atomic radii (ProtOr, Bondi or a user table). See docs/structures.md.
#pragma once

#include <cstdint>
#include <limits>
#include <molmra/callbacks.hpp>
#include <molmra/mesh.hpp>
#include <string>
#include <vector>

namespace molmra {

/// One selected atom. Coordinates in Angstrom, radius in Angstrom, charge in e.
struct Atom {
    Vec3 position = Vec3::Zero();
    double radius = 0.0;  ///< Angstrom, >= 0 (0 only from a PQR file's own radii)
    /// Partial charge in e: from the PQR file, NaN when the file format has none.
    double charge = std::numeric_limits<double>::quiet_NaN();
    double occupancy = 1.0;           ///< occupancy of the file (1 for PQR)
    std::int32_t serial = 0;          ///< atom serial number of the file
    std::int32_t residue_number = 0;  ///< residue sequence number (author numbering)
    char insertion_code = ' ';        ///< residue insertion code (' ' if none)
    char altloc = ' ';                ///< alternate location of the kept conformer (' ' if none)
    Index chain = 0;                  ///< index into Structure::chains
    std::string atom_name;            ///< e.g. "CA"
    std::string residue_name;         ///< e.g. "LYS"
    std::string element;              ///< e.g. "C", "SE" (upper case)
    bool hetatm = false;              ///< from a HETATM record
};

/// How many atoms of the chosen model each selection rule dropped. Every dropped atom is
/// counted once, in the first class that drops it, in this order: other_chains, waters,
/// hydrogens, hetatm, altlocs, duplicates. So `read == used + other_chains + waters +
/// hydrogens + hetatm + altlocs + duplicates`.
struct SelectionSummary {
    std::size_t read = 0;  ///< atoms of the chosen model
    std::size_t used = 0;  ///< atoms selected
    std::size_t hydrogens = 0, waters = 0, hetatm = 0, altlocs = 0, other_chains = 0;
    /// Selected atoms at exactly the position of an earlier selected atom (a file listing its
    /// atoms twice): coincident balls have no surface between them.
    std::size_t duplicates = 0;
    std::size_t unknown_radii = 0;  ///< selected atoms that got an element (fallback) radius
    int model = 0;                  ///< number of the model read (1 when the file has none)
    /// One line, e.g. "602 of 660 atoms used (dropped: 58 waters)" or "... (nothing dropped)".
    std::string line() const;
};

/// Radii sets: ProtOr (Tsai et al. 1999, FreeSASA's default), Bondi (1964, PyMOL's), or a
/// user table file.
enum class RadiiSet { ProtOr, Bondi, File };

/// Options of read_structure(); the defaults are FreeSASA's defaults.
struct ReadStructureOptions {
    /// Model number (the MODEL record serial, mmCIF pdbx_PDB_model_num); 0 = the first model
    /// of the file. A number the file does not have is an InvalidArgument.
    int model = 0;
    /// Chain names (author chain ids) to keep; empty keeps all. A name the chosen model
    /// does not have is an InvalidArgument.
    std::vector<std::string> chains;
    bool hetatm = false;     ///< keep HETATM records (waters still need `waters`)
    bool hydrogens = false;  ///< keep hydrogen (and deuterium) atoms
    bool waters = false;     ///< keep water molecules (HOH, WAT, DOD, ...), HETATM or not
    RadiiSet radii = RadiiSet::ProtOr;
    /// For RadiiSet::File: a text file of lines `RESNAME ATOMNAME RADIUS` (`*` as residue
    /// matches any residue) or `ELEMENT RADIUS`; `#` starts a comment. Lookup order: residue
    /// and atom, `*` and atom, element; atoms matching none get the ProtOr radius (or the
    /// element fallback) with a warning.
    std::string radii_file;
    /// PQR input: use the file's radii (true) or the chosen set (false). Charges are always
    /// read.
    bool pqr_radii = true;
    Logger log;  ///< warnings: every unknown atom type that got an element radius, every repair
};

/// A selected set of atoms with its provenance.
struct Structure {
    std::string source;  ///< file name, for messages
    std::vector<Atom> atoms;
    std::vector<std::string> chains;  ///< names of the chains of the selected atoms, indexed by
                                      ///< Atom::chain, in file order
    SelectionSummary summary;
    bool has_charges = false;  ///< true for PQR input
};

/// Structure file formats.
enum class StructureFormat { Auto, Pdb, Mmcif, Pqr };

/// The format of @p path from its extension (after removing `.gz`): `.pdb`, `.ent` -> Pdb;
/// `.cif`, `.mmcif` -> Mmcif; `.pqr` -> Pqr; anything else -> Auto (read_structure then
/// decides from the content: `data_` starts mmCIF, otherwise PDB). A `.pdb` file whose content
/// starts with `data_` is read as mmCIF.
StructureFormat structure_format_from_path(const std::string& path);

/// Reads and selects the atoms of @p path (.pdb, .ent, .cif, .mmcif, .pqr, each optionally
/// .gz; gzip data is recognised by its magic bytes). Selection, in FreeSASA's defaults: one
/// model; no waters, hydrogens or HETATM records unless asked for; the chains asked for; one
/// conformer per atom (among atoms with an alternate location, the one of highest occupancy,
/// ties to the first in the file). Radii: see atom_radius(); PQR files give their own radii
/// (see ReadStructureOptions::pqr_radii) and charges.
///
/// Throws IoError naming the file for: a missing or unreadable file; malformed records
/// (with the line number: an ATOM/HETATM line too short or with non-numeric coordinates,
/// a PQR record without its 5 numeric fields, an mmCIF syntax error); a file without any
/// atom coordinates; absurd coordinates (NaN, infinite, |x| > 1e5 Angstrom) or PQR radii
/// (negative, NaN, > 20 Angstrom); a malformed radii file. Throws InvalidArgument naming the
/// file for a model or chain the file does not have and for an empty selection.
Structure read_structure(const std::string& path, const ReadStructureOptions& options = {});

/// The radius (Angstrom) of an atom under @p set (ProtOr or Bondi) from residue name, atom
/// name and element (upper or mixed case). ProtOr: the class of the (residue, atom) pair
/// from FreeSASA's protor.config (standard amino acids, SEC, PYL, MSE, ASX, GLX, ACE, NH2,
/// HOH, RNA and DNA nucleotides). Bondi: by element as PyMOL (H 1.20, C 1.70, N 1.55, O 1.52,
/// F 1.47, P 1.80, S 1.80, Cl 1.75, Se 1.90, Br 1.85). NaN if the set has no rule for it
/// (read_structure then uses fallback_radius() and warns); NaN for RadiiSet::File.
double atom_radius(RadiiSet set, const std::string& residue_name, const std::string& atom_name,
                   const std::string& element);

/// The radius (Angstrom) read_structure gives an atom that @p set has no rule for: for ProtOr
/// (and File) FreeSASA's guess by element (van der Waals radii of Mantina et al. 2009 and
/// others, as FreeSASA 2.1.2), for Bondi PyMOL's 1.80; 1.80 for an unknown element.
double fallback_radius(RadiiSet set, const std::string& element);

}  // namespace molmra

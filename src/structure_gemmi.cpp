// PDB and mmCIF reading through gemmi (header-only in the Debian 12 package 0.5.7). Kept in
// its own translation unit: gemmi's headers are large and slow to compile.
#include <cstdlib>
#include <exception>
#include <gemmi/cif.hpp>
#include <gemmi/mmcif.hpp>
#include <gemmi/pdb.hpp>
#include <gemmi/resinfo.hpp>
#include <molmra/error.hpp>
#include <stdexcept>
#include <string>
#include <string_view>

#include "structure_detail.hpp"

namespace molmra::detail {

namespace {

int model_number(const std::string& name, int fallback) {
    char* end = nullptr;
    const long v = std::strtol(name.c_str(), &end, 10);
    if (end == name.c_str() || *end != '\0' || v < -1000000000L || v > 1000000000L) return fallback;
    return static_cast<int>(v);
}

/// HETATM or ATOM: the record type when the file has it (PDB, mmCIF group_PDB); else (an
/// mmCIF without group_PDB, as gemmi 0.5.7 writes) from the entity type, and for residues
/// outside any entity from the residue table (standard residues are ATOM).
bool is_hetatm(const gemmi::Residue& res) {
    if (res.het_flag == 'H') return true;
    if (res.het_flag == 'A') return false;
    switch (res.entity_type) {
        case gemmi::EntityType::Polymer:
            return false;
        case gemmi::EntityType::NonPolymer:
        case gemmi::EntityType::Water:
        case gemmi::EntityType::Branched:
            return true;
        default:
            break;
    }
    const gemmi::ResidueInfo info = gemmi::find_tabulated_residue(res.name);
    return !(info.found() && info.is_standard() && !info.is_water());
}

std::vector<RawModel> convert(const gemmi::Structure& st) {
    std::vector<RawModel> models;
    models.reserve(st.models.size());
    for (const gemmi::Model& m : st.models) {
        RawModel rm;
        rm.number = model_number(m.name, static_cast<int>(models.size()) + 1);
        for (const gemmi::Chain& ch : m.chains) {
            for (const gemmi::Residue& res : ch.residues) {
                const bool hetatm = is_hetatm(res);
                for (const gemmi::Atom& a : res.atoms) {
                    RawAtom r;
                    r.position = Vec3(a.pos.x, a.pos.y, a.pos.z);
                    r.occupancy = a.occ;
                    r.serial = a.serial;
                    r.residue_number = res.seqid.num.has_value() ? res.seqid.num.value : 0;
                    r.insertion_code = res.seqid.icode == '\0' ? ' ' : res.seqid.icode;
                    r.altloc = a.altloc == '\0' ? ' ' : a.altloc;
                    r.hetatm = hetatm;
                    r.chain = ch.name;
                    r.residue_name = res.name;
                    r.atom_name = a.name;
                    r.element =
                        a.element == gemmi::El::X ? std::string() : std::string(a.element.uname());
                    rm.atoms.push_back(std::move(r));
                }
            }
        }
        models.push_back(std::move(rm));
    }
    return models;
}

// The categories of an mmCIF block that hold the atoms and the cell.
gemmi::cif::Block atom_categories(const gemmi::cif::Block& block) {
    gemmi::cif::Block out(block.name);
    for (const gemmi::cif::Item& item : block.items) {
        std::string_view tag;
        if (item.type == gemmi::cif::ItemType::Pair)
            tag = item.pair[0];
        else if (item.type == gemmi::cif::ItemType::Loop && !item.loop.tags.empty())
            tag = item.loop.tags[0];
        for (std::string_view keep : {"_atom_site.", "_cell.", "_symmetry.", "_entry."})
            if (tag.substr(0, keep.size()) == keep) out.items.push_back(item);
    }
    return out;
}

// A library message on one line, without trailing blanks.
std::string one_line(std::string msg) {
    while (!msg.empty() && (msg.back() == '\n' || msg.back() == ' ')) msg.pop_back();
    for (char& c : msg)
        if (c == '\n') c = ' ';
    return msg;
}

}  // namespace

std::vector<RawModel> read_with_gemmi(const std::string& path, const std::string& bytes, bool cif,
                                      std::string* repair) {
    gemmi::Structure st;
    try {
        if (cif) {
            const gemmi::cif::Document doc =
                gemmi::cif::read_memory(bytes.data(), bytes.size(), path.c_str());
            if (doc.blocks.empty()) fail<IoError>(path, ": no data block in the mmCIF file");
            try {
                st = gemmi::make_structure_from_block(doc.blocks.at(0));
            } catch (const std::exception& e) {
                // A malformed category that the atoms do not need (a _struct_ref without one
                // of its items, say): the atoms again, from the atom categories alone.
                std::string first = e.what();
                try {
                    st = gemmi::make_structure_from_block(atom_categories(doc.blocks.at(0)));
                } catch (const std::exception&) {
                    throw std::runtime_error(first);
                }
                if (repair)
                    *repair = concat("the structure's other categories could not be read (",
                                     one_line(first), "); read the atoms from _atom_site alone");
            }
        } else {
            st = gemmi::read_pdb_from_memory(bytes.data(), bytes.size(), path);
        }
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        const std::string msg = one_line(e.what());
        if (msg.rfind(path, 0) == 0) fail<IoError>(msg);
        fail<IoError>(path, ": ", msg);
    }
    return convert(st);
}

}  // namespace molmra::detail

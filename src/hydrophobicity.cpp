// Hydrophobicity of surface vertices (nearest-atom residue value and a smooth field) and the
// atom grid behind the nearest-atom queries. See include/molmra/hydrophobicity.hpp.
#include <omp.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <limits>
#include <map>
#include <molmra/error.hpp>
#include <molmra/hydrophobicity.hpp>
#include <string>
#include <unordered_map>

#include "threads.hpp"

namespace molmra {

namespace {

std::string what(const Structure& s) {
    return s.source.empty() ? std::string("structure") : s.source;
}

// ---------------------------------------------------------------------------------------------
// Scales

// One row per residue: the value in each scale, positive = hydrophobic.
//  - Kyte and Doolittle, J. Mol. Biol. 157:105 (1982);
//  - Eisenberg, Schwarz, Komaromy and Wall, J. Mol. Biol. 179:125 (1984), normalised consensus;
//  - Wimley, Creamer and White, Biochemistry 35:5109 (1996): whole-residue water -> octanol
//    transfer free energies dG_woct (kcal/mol), negated here; charged Arg, Asp, Glu, His, Lys in
//    the main rows, the neutral His, Asp, Glu in the last three;
//  - Hopp and Woods, PNAS 78:3824 (1981): hydrophilicity, negated here.
struct Row {
    const char* name;
    double kd, eisenberg, wimley_white, hopp_woods;
};
// clang-format off
constexpr Row kRows[] = {
    //        KD     Eisenberg  -dG_woct  -HoppWoods
    {"ALA",   1.8,    0.62,     -0.50,     0.5},
    {"ARG",  -4.5,   -2.53,     -1.81,    -3.0},
    {"ASN",  -3.5,   -0.78,     -0.85,    -0.2},
    {"ASP",  -3.5,   -0.90,     -3.64,    -3.0},
    {"CYS",   2.5,    0.29,      0.02,     1.0},
    {"GLN",  -3.5,   -0.85,     -0.77,    -0.2},
    {"GLU",  -3.5,   -0.74,     -3.63,    -3.0},
    {"GLY",  -0.4,    0.48,     -1.15,     0.0},
    {"HIS",  -3.2,   -0.40,     -2.33,     0.5},
    {"ILE",   4.5,    1.38,      1.12,     1.8},
    {"LEU",   3.8,    1.06,      1.25,     1.8},
    {"LYS",  -3.9,   -1.50,     -2.80,    -3.0},
    {"MET",   1.9,    0.64,      0.67,     1.3},
    {"PHE",   2.8,    1.19,      1.71,     2.5},
    {"PRO",  -1.6,    0.12,     -0.14,     0.0},
    {"SER",  -0.8,   -0.18,     -0.46,    -0.3},
    {"THR",  -0.7,   -0.05,     -0.25,     0.4},
    {"TRP",  -0.9,    0.81,      2.09,     3.4},
    {"TYR",  -1.3,    0.26,      0.71,     2.3},
    {"VAL",   4.2,    1.08,      0.46,     1.5},
    // Neutral forms: only Wimley-White distinguishes them.
    {"HIS0", -3.2,   -0.40,     -0.11,     0.5},
    {"ASP0", -3.5,   -0.90,     -0.43,    -3.0},
    {"GLU0", -3.5,   -0.74,     -0.11,    -3.0},
};
// clang-format on
constexpr int kNumStandard = 20;

// Residue codes: indices into kRows, then the ambiguous and the zero classes.
// clang-format off
enum Res : int {
    ALA = 0, ARG, ASN, ASP, CYS, GLN, GLU, GLY, HIS, ILE, LEU, LYS, MET, PHE, PRO, SER, THR,
    TRP, TYR, VAL, HIS0, ASP0, GLU0,
    ASX,   // mean of ASP and ASN
    GLX,   // mean of GLU and GLN
    ZERO,  // known non-amino-acid: nucleotides, waters, caps
    kNumRes
};
// clang-format on
static_assert(sizeof(kRows) / sizeof(kRows[0]) == ASX, "one row per residue code below ASX");

void check_scale(HydrophobicityScale s) {
    switch (s) {
        case HydrophobicityScale::KyteDoolittle:
        case HydrophobicityScale::Eisenberg:
        case HydrophobicityScale::WimleyWhiteOctanol:
        case HydrophobicityScale::HoppWoods:
            return;
    }
    fail<InvalidArgument>("hydrophobicity: unknown scale ", static_cast<int>(s));
}

double column(const Row& row, HydrophobicityScale s) {
    switch (s) {
        case HydrophobicityScale::KyteDoolittle:
            return row.kd;
        case HydrophobicityScale::Eisenberg:
            return row.eisenberg;
        case HydrophobicityScale::WimleyWhiteOctanol:
            return row.wimley_white;
        case HydrophobicityScale::HoppWoods:
            return row.hopp_woods;
    }
    fail<InvalidArgument>("hydrophobicity: unknown scale ", static_cast<int>(s));
}

double value(HydrophobicityScale s, int r) {
    switch (r) {
        case ASX:
            return 0.5 * (column(kRows[ASP], s) + column(kRows[ASN], s));
        case GLX:
            return 0.5 * (column(kRows[GLU], s) + column(kRows[GLN], s));
        case ZERO:
            return 0.0;
        default:
            return column(kRows[r], s);
    }
}

const std::unordered_map<std::string, int>& name_map() {
    static const std::unordered_map<std::string, int> m = [] {
        std::unordered_map<std::string, int> r;
        for (int i = 0; i < kNumStandard; ++i) r[kRows[i].name] = i;
        // clang-format off
        const std::pair<const char*, int> aliases[] = {
            // Protonation and force-field variants.
            {"HID", HIS0}, {"HIE", HIS0}, {"HSD", HIS0}, {"HSE", HIS0}, {"HISD", HIS0},
            {"HISE", HIS0}, {"HISA", HIS0}, {"HISB", HIS0}, {"HIP", HIS}, {"HSP", HIS},
            {"HISH", HIS}, {"ASH", ASP0}, {"ASPH", ASP0}, {"GLH", GLU0}, {"GLUH", GLU0},
            {"LYN", LYS}, {"LYSH", LYS}, {"LYSN", LYS}, {"CYX", CYS}, {"CYM", CYS},
            {"CYS2", CYS}, {"CYSH", CYS},
            // Modified and non-standard amino acids.
            {"MSE", MET}, {"SEC", CYS}, {"PYL", LYS}, {"SEP", SER}, {"TPO", THR}, {"PTR", TYR},
            {"HYP", PRO}, {"MLY", LYS}, {"M3L", LYS}, {"ALY", LYS}, {"KCX", LYS}, {"CSO", CYS},
            {"CSD", CYS}, {"CME", CYS}, {"OCS", CYS}, {"NLE", LEU}, {"FME", MET}, {"PCA", GLU},
            {"ASX", ASX}, {"GLX", GLX},
            // D-amino acids.
            {"DAL", ALA}, {"DAR", ARG}, {"DSG", ASN}, {"DAS", ASP}, {"DCY", CYS}, {"DGN", GLN},
            {"DGL", GLU}, {"DHI", HIS}, {"DIL", ILE}, {"DLE", LEU}, {"DLY", LYS}, {"MED", MET},
            {"DPN", PHE}, {"DPR", PRO}, {"DSN", SER}, {"DTH", THR}, {"DTR", TRP}, {"DTY", TYR},
            {"DVA", VAL},
            // Waters and caps.
            {"HOH", ZERO}, {"WAT", ZERO}, {"DOD", ZERO}, {"H2O", ZERO}, {"SOL", ZERO},
            {"TIP", ZERO}, {"TIP3", ZERO}, {"ACE", ZERO}, {"NME", ZERO}, {"NMA", ZERO},
            {"NH2", ZERO}};
        // clang-format on
        for (const auto& [n, v] : aliases) r[n] = v;
        for (const char* n :
             {"A",  "C",  "G",  "U",  "T",  "I",  "N",   "DA",  "DC",  "DG",  "DT", "DU",
              "DI", "DN", "RA", "RC", "RG", "RU", "ADE", "CYT", "GUA", "URA", "THY"}) {
            r[n] = ZERO;
            r[std::string(n) + "5"] = ZERO;  // Amber 5'- and 3'-terminal nucleotides
            r[std::string(n) + "3"] = ZERO;
        }
        return r;
    }();
    return m;
}

std::string upper_trim(std::string_view s) {
    std::size_t b = 0, e = s.size();
    while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
    while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
    std::string o(s.substr(b, e - b));
    for (char& c : o) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    return o;
}

// Res code of a residue name, or -1.
int residue_code(std::string_view name) {
    const std::string n = upper_trim(name);
    const auto& m = name_map();
    if (const auto it = m.find(n); it != m.end()) return it->second;
    // Amber N- and C-terminal residues: NALA, CHIE, ...
    if (n.size() == 4 && (n[0] == 'N' || n[0] == 'C')) {
        const auto it = m.find(n.substr(1));
        if (it != m.end() && it->second < ASX) return it->second;
    }
    return -1;
}

// ---------------------------------------------------------------------------------------------
// Field weight

struct FieldWeight {
    double inv2s2, cutoff, taper_start, inv_taper;
    explicit FieldWeight(const HydrophobicityOptions& o)
        : inv2s2(1.0 / (2.0 * o.decay_length * o.decay_length)),
          cutoff(o.cutoff),
          taper_start(0.8 * o.cutoff),
          inv_taper(1.0 / (0.2 * o.cutoff)) {}
    double operator()(double d) const {
        if (d >= cutoff) return 0.0;
        double w = std::exp(-d * d * inv2s2);
        if (d > taper_start) {
            const double t = (cutoff - d) * inv_taper;
            w *= t * t * (3.0 - 2.0 * t);
        }
        return w;
    }
};

void check_options(const HydrophobicityOptions& o) {
    if (!(o.decay_length > 0.0 && o.decay_length <= 10.0))
        fail<InvalidArgument>("hydrophobicity: decay_length must be in (0, 10] Angstrom (got ",
                              o.decay_length, ")");
    if (!(o.cutoff > 0.0 && o.cutoff <= 30.0))
        fail<InvalidArgument>("hydrophobicity: cutoff must be in (0, 30] Angstrom (got ", o.cutoff,
                              ")");
    if (!(o.max_distance > 0.0 && std::isfinite(o.max_distance)))
        fail<InvalidArgument>("hydrophobicity: max_distance must be a positive number (got ",
                              o.max_distance, ")");
    if (!(o.max_far_fraction >= 0.0 && o.max_far_fraction <= 1.0))
        fail<InvalidArgument>("hydrophobicity: max_far_fraction must be in [0, 1] (got ",
                              o.max_far_fraction, ")");
    if (o.threads < 0) fail<InvalidArgument>("hydrophobicity: threads must be >= 0");
    check_scale(o.scale);
}

std::string fmt_box(const Vec3& lo, const Vec3& hi) {
    return detail::concat("[", lo.x(), ", ", hi.x(), "] x [", lo.y(), ", ", hi.y(), "] x [", lo.z(),
                          ", ", hi.z(), "]");
}

// The bounding-box part of the mesh/structure test (MeshFitOptions).
void check_boxes(const Vec3& mlo, const Vec3& mhi, const AtomGrid& grid, double max_distance,
                 std::string_view who, const Structure& s) {
    Vec3 alo = grid.centre(0), ahi = alo;
    for (Index i = 1; i < grid.size(); ++i) {
        alo = alo.cwiseMin(grid.centre(i));
        ahi = ahi.cwiseMax(grid.centre(i));
    }
    const double grow = grid.max_radius() + max_distance;
    const Vec3 glo = alo - Vec3::Constant(grow), ghi = ahi + Vec3::Constant(grow);
    if ((mhi.array() < glo.array()).any() || (mlo.array() > ghi.array()).any())
        fail<InvalidArgument>(who, ": ", what(s),
                              ": the mesh does not belong to the structure: its bounding box ",
                              fmt_box(mlo, mhi), " is disjoint from the atoms' ", fmt_box(alo, ahi),
                              " grown by ", grow, " Angstrom");
}

// The far-vertex part of the mesh/structure test, on the per-vertex distances to the nearest
// atom surface.
void check_far(const std::vector<double>& dist, const MeshFitOptions& o, std::string_view who,
               const Structure& s) {
    const std::size_t n = dist.size();
    std::size_t far = 0, worst = 0;
    for (std::size_t v = 0; v < n; ++v) {
        if (dist[v] > o.max_distance) ++far;
        if (dist[v] > dist[worst]) worst = v;
    }
    if (far == 0) return;
    const std::string msg =
        detail::concat(far, " of ", n, " mesh vertices are farther than ", o.max_distance,
                       " Angstrom from every atom surface (the farthest, vertex ", worst, ", by ",
                       dist[worst], " Angstrom)");
    if (static_cast<double>(far) > o.max_far_fraction * static_cast<double>(n))
        fail<InvalidArgument>(who, ": ", what(s),
                              ": the mesh does not belong to the structure: ", msg,
                              "; allowed are ", o.max_far_fraction * 100.0, " %");
    log_message(o.log, LogLevel::Warning, detail::concat(who, ": ", what(s), ": ", msg));
}

// Both modes of hydrophobicity(); either output may be null.
void compute(const Mesh& mesh, const Structure& s, const HydrophobicityOptions& o,
             std::vector<double>* nearest_out, std::vector<double>* field_out) {
    check_options(o);
    if (s.atoms.empty())
        fail<InvalidArgument>("hydrophobicity: ", what(s), ": the structure has no atoms");
    const Index n = mesh.num_vertices();
    if (n == 0) fail<InvalidArgument>("hydrophobicity: ", what(s), ": the mesh has no vertices");
    Vec3 mlo = Vec3::Constant(std::numeric_limits<double>::infinity()), mhi = -mlo;
    for (Index v = 0; v < n; ++v) {
        const Vec3 p = mesh.position(v);
        if (!p.allFinite())
            fail<InvalidArgument>("hydrophobicity: ", what(s), ": mesh vertex ", v,
                                  " has a non-finite position");
        mlo = mlo.cwiseMin(p);
        mhi = mhi.cwiseMax(p);
    }
    const AtomGrid grid(s);
    check_boxes(mlo, mhi, grid, o.max_distance, "hydrophobicity", s);

    // Per-atom values; one warning per unknown residue name.
    std::vector<double> h(s.atoms.size());
    {
        std::unordered_map<std::string, int> code;
        std::map<std::string, std::size_t> unknown;  // name -> atom count, sorted for messages
        for (std::size_t i = 0; i < s.atoms.size(); ++i) {
            const std::string& name = s.atoms[i].residue_name;
            auto it = code.find(name);
            if (it == code.end()) it = code.emplace(name, residue_code(name)).first;
            if (it->second < 0) {
                ++unknown[upper_trim(name)];
                h[i] = 0.0;
            } else {
                h[i] = value(o.scale, it->second);
            }
        }
        for (const auto& [name, count] : unknown)
            log_message(
                o.log, LogLevel::Warning,
                detail::concat("hydrophobicity: ", what(s), ": residue name '", name, "' (", count,
                               count == 1 ? " atom" : " atoms", ") is not in the ",
                               hydrophobicity_scale_name(o.scale), " scale; its atoms get 0"));
    }

    const int threads = detail::thread_count(o.threads);
    std::vector<Index> near(n);
    std::vector<double> dist(n);
    std::vector<double> field;
    if (field_out) {
        // One traversal of the atoms within the cutoff gives the field and, when the nearest
        // atom surface is certain to be among them (best + max radius <= cutoff, the test of
        // AtomGrid::nearest), the nearest atom too.
        field.resize(n);
        const FieldWeight w(o);
        const double rmax = grid.max_radius();
#pragma omp parallel for schedule(dynamic, 1024) num_threads(threads)
        for (Index v = 0; v < n; ++v) {
            const Vec3 x = mesh.position(v);
            double sw = 0.0, shw = 0.0, best = std::numeric_limits<double>::infinity();
            double hlo = best, hhi = -best;
            Index bi = kInvalid;
            grid.for_each_within(x, o.cutoff, [&](Index a, double d) {
                const double ds = d - grid.radius(a);
                if (ds < best || (ds == best && a < bi)) {
                    best = ds;
                    bi = a;
                }
                const double wa = w(d);
                if (wa <= 0.0) return;
                sw += wa;
                shw += wa * h[a];
                hlo = std::min(hlo, h[a]);
                hhi = std::max(hhi, h[a]);
            });
            if (bi != kInvalid && best + rmax <= o.cutoff) {
                near[v] = bi;
                dist[v] = best;
            } else {
                near[v] = grid.nearest(x, &dist[v]);
            }
            // A convex combination: clamp the rounding of the sums back into its range.
            field[v] = sw > 0.0 ? std::clamp(shw / sw, hlo, hhi) : h[near[v]];
        }
    } else {
#pragma omp parallel for schedule(dynamic, 4096) num_threads(threads)
        for (Index v = 0; v < n; ++v) near[v] = grid.nearest(mesh.position(v), &dist[v]);
    }

    check_far(dist, MeshFitOptions{o.max_distance, o.max_far_fraction, o.log}, "hydrophobicity", s);

    if (nearest_out) {
        nearest_out->resize(n);
        for (Index v = 0; v < n; ++v) (*nearest_out)[v] = h[near[v]];
    }
    if (field_out) *field_out = std::move(field);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// AtomGrid

AtomGrid::AtomGrid(const Structure& s) {
    const std::size_t na = s.atoms.size();
    if (na == 0) fail<InvalidArgument>(what(s), ": the structure has no atoms");
    if (na >= static_cast<std::size_t>(kInvalid))
        fail<InvalidArgument>(what(s), ": too many atoms (", na, ")");
    centre_.resize(na);
    radius_.resize(na);
    for (std::size_t i = 0; i < na; ++i) {
        const Atom& a = s.atoms[i];
        if (!a.position.allFinite())
            fail<InvalidArgument>(what(s), ": atom ", a.serial, " has non-finite coordinates");
        if (!(a.radius >= 0.0 && std::isfinite(a.radius)))
            fail<InvalidArgument>(what(s), ": atom ", a.serial, " has an invalid radius ",
                                  a.radius);
        centre_[i] = a.position;
        radius_[i] = a.radius;
        rmax_ = std::max(rmax_, a.radius);
    }
    origin_ = centre_[0];
    hi_ = centre_[0];
    for (const Vec3& c : centre_) {
        origin_ = origin_.cwiseMin(c);
        hi_ = hi_.cwiseMax(c);
    }
    // Cells of 3.5 A (about two atoms each in a protein; measured fastest for the 5 A field), grown
    // when the atoms are so spread out that the grid would exceed ~4 cells per atom.
    const Vec3 ext = hi_ - origin_;
    const double limit = 4.0 * static_cast<double>(na) + 4096.0;
    cell_ = 3.5;
    for (int iter = 0; iter < 200; ++iter) {
        double cells = 1.0;
        for (int a = 0; a < 3; ++a) cells *= std::floor(ext[a] / cell_) + 1.0;
        if (cells <= limit) break;
        cell_ *= std::max(1.01, std::cbrt(cells / limit));
    }
    std::size_t total = 1;
    for (int a = 0; a < 3; ++a) {
        n_[a] = static_cast<int>(std::floor(ext[a] / cell_)) + 1;
        total *= static_cast<std::size_t>(n_[a]);
    }
    start_.assign(total + 1, 0);
    std::vector<std::uint32_t> cell_of(na);
    for (std::size_t i = 0; i < na; ++i) {
        int c[3];
        for (int a = 0; a < 3; ++a)
            c[a] = std::min(n_[a] - 1, static_cast<int>((centre_[i][a] - origin_[a]) / cell_));
        cell_of[i] = static_cast<std::uint32_t>(cell_index(c[0], c[1], c[2]));
        ++start_[cell_of[i] + 1];
    }
    for (std::size_t c = 0; c < total; ++c) start_[c + 1] += start_[c];
    items_.resize(na);
    std::vector<std::uint32_t> fill(start_.begin(), start_.end() - 1);
    for (std::size_t i = 0; i < na; ++i) items_[fill[cell_of[i]]++] = static_cast<Index>(i);
    sorted_centre_.resize(na);
    sorted_radius_.resize(na);
    for (std::size_t k = 0; k < na; ++k) {
        sorted_centre_[k] = centre_[items_[k]];
        sorted_radius_[k] = radius_[items_[k]];
    }
}

void AtomGrid::cell_range(const Vec3& x, double radius, int lo[3], int hi[3]) const {
    for (int a = 0; a < 3; ++a) {
        const double top = n_[a] - 1;
        lo[a] = static_cast<int>(
            std::clamp(std::floor((x[a] - radius - origin_[a]) / cell_), 0.0, top));
        hi[a] = static_cast<int>(
            std::clamp(std::floor((x[a] + radius - origin_[a]) / cell_), 0.0, top));
    }
}

Index AtomGrid::nearest(const Vec3& x, double* distance) const {
    // Radius beyond which every atom centre is inside the query ball (with a margin for
    // rounding), and the distance from x to the box of the centres.
    double far2 = 0.0, box2 = 0.0;
    for (int a = 0; a < 3; ++a) {
        const double f = std::max(std::abs(x[a] - origin_[a]), std::abs(x[a] - hi_[a]));
        const double b = std::max({origin_[a] - x[a], x[a] - hi_[a], 0.0});
        far2 += f * f;
        box2 += b * b;
    }
    const double far = std::sqrt(far2) * (1.0 + 1e-12) + 1e-9;
    // First radius: enough when x is within 2 A of an atom surface (any SES or vdW vertex).
    double R = std::min(far, std::sqrt(box2) + rmax_ + 2.0);
    for (;;) {
        double best = std::numeric_limits<double>::infinity();
        Index bi = kInvalid;
        visit(x, R, [&](std::uint32_t slot, double d2) {
            const double d = std::sqrt(d2) - sorted_radius_[slot];
            const Index i = items_[slot];
            if (d < best || (d == best && i < bi)) {
                best = d;
                bi = i;
            }
        });
        // Every atom j with d_j <= best has |x - c_j| <= best + rmax <= R: it was visited.
        if (bi != kInvalid && (best + rmax_ <= R || R >= far)) {
            if (distance) *distance = best;
            return bi;
        }
        if (R >= far) break;  // cannot happen (every atom is within far); scan below
        R = std::min(2.0 * R, far);
    }
    double best = std::numeric_limits<double>::infinity();
    Index bi = 0;
    for (Index i = 0; i < centre_.size(); ++i) {
        const double d = (x - centre_[i]).norm() - radius_[i];
        if (d < best) {
            best = d;
            bi = i;
        }
    }
    if (distance) *distance = best;
    return bi;
}

std::vector<Index> nearest_atoms(const Mesh& mesh, const Structure& structure,
                                 std::vector<double>* distances) {
    const Index n = mesh.num_vertices();
    for (Index v = 0; v < n; ++v)
        if (!mesh.position(v).allFinite())
            fail<InvalidArgument>("nearest_atoms: ", what(structure), ": mesh vertex ", v,
                                  " has a non-finite position");
    const AtomGrid grid(structure);
    std::vector<Index> out(n);
    if (distances) distances->resize(n);
    double* dist = distances ? distances->data() : nullptr;
#pragma omp parallel for schedule(dynamic, 4096)
    for (Index v = 0; v < n; ++v)
        out[v] = grid.nearest(mesh.position(v), dist ? dist + v : nullptr);
    return out;
}

void check_mesh_fits(const Mesh& mesh, const Structure& structure, std::string_view who,
                     const MeshFitOptions& o) {
    if (!(o.max_distance > 0.0 && std::isfinite(o.max_distance)))
        fail<InvalidArgument>(who, ": max_distance must be > 0 (got ", o.max_distance, ")");
    if (!(o.max_far_fraction >= 0.0 && o.max_far_fraction <= 1.0))
        fail<InvalidArgument>(who, ": max_far_fraction must be in [0, 1] (got ", o.max_far_fraction,
                              ")");
    if (structure.atoms.empty())
        fail<InvalidArgument>(who, ": ", what(structure), ": the structure has no atoms");
    if (mesh.num_vertices() == 0)
        fail<InvalidArgument>(who, ": ", what(structure), ": the mesh has no vertices");
    Vec3 mlo = Vec3::Constant(std::numeric_limits<double>::infinity()), mhi = -mlo;
    for (Index v = 0; v < mesh.num_vertices(); ++v) {
        const Vec3 p = mesh.position(v);
        if (!p.allFinite())
            fail<InvalidArgument>(who, ": ", what(structure), ": mesh vertex ", v,
                                  " has a non-finite position");
        mlo = mlo.cwiseMin(p);
        mhi = mhi.cwiseMax(p);
    }
    const AtomGrid grid(structure);
    check_boxes(mlo, mhi, grid, o.max_distance, who, structure);
    std::vector<double> dist(mesh.num_vertices());
#pragma omp parallel for schedule(dynamic, 4096)
    for (Index v = 0; v < mesh.num_vertices(); ++v) grid.nearest(mesh.position(v), &dist[v]);
    check_far(dist, o, who, structure);
}

// ---------------------------------------------------------------------------------------------
// Scales

std::string_view hydrophobicity_scale_name(HydrophobicityScale scale) {
    switch (scale) {
        case HydrophobicityScale::KyteDoolittle:
            return "kyte_doolittle";
        case HydrophobicityScale::Eisenberg:
            return "eisenberg";
        case HydrophobicityScale::WimleyWhiteOctanol:
            return "wimley_white_octanol";
        case HydrophobicityScale::HoppWoods:
            return "hopp_woods";
    }
    return "unknown";
}

HydrophobicityScale parse_hydrophobicity_scale(std::string_view name) {
    std::string n;
    for (char c : name)
        n += c == '-' ? '_' : static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (n == "kyte_doolittle" || n == "kd") return HydrophobicityScale::KyteDoolittle;
    if (n == "eisenberg") return HydrophobicityScale::Eisenberg;
    if (n == "wimley_white_octanol" || n == "wimley_white" || n == "ww")
        return HydrophobicityScale::WimleyWhiteOctanol;
    if (n == "hopp_woods" || n == "hw") return HydrophobicityScale::HoppWoods;
    fail<InvalidArgument>("unknown hydrophobicity scale '", name,
                          "' (valid: kyte_doolittle (kd), eisenberg, wimley_white_octanol "
                          "(ww), hopp_woods (hw))");
}

std::pair<double, double> hydrophobicity_range(HydrophobicityScale scale) {
    check_scale(scale);
    double lo = 0.0, hi = 0.0;  // 0 is in every scale's range (nucleotides, waters, caps)
    for (int r = 0; r < kNumRes; ++r) {
        lo = std::min(lo, value(scale, r));
        hi = std::max(hi, value(scale, r));
    }
    return {lo, hi};
}

std::optional<double> residue_hydrophobicity(HydrophobicityScale scale,
                                             std::string_view residue_name) {
    const int r = residue_code(residue_name);
    if (r < 0) return std::nullopt;
    check_scale(scale);
    return value(scale, r);
}

std::string hydropathy_attribute_name(HydrophobicityScale scale) {
    switch (scale) {
        case HydrophobicityScale::KyteDoolittle:
            return "kd_hydropathy";
        case HydrophobicityScale::Eisenberg:
            return "hydropathy_eisenberg";
        case HydrophobicityScale::WimleyWhiteOctanol:
            return "hydropathy_wimley_white";
        case HydrophobicityScale::HoppWoods:
            return "hydropathy_hopp_woods";
    }
    fail<InvalidArgument>("hydrophobicity: unknown scale ", static_cast<int>(scale));
}

std::string hydrophobicity_field_attribute_name(HydrophobicityScale scale) {
    switch (scale) {
        case HydrophobicityScale::KyteDoolittle:
            return "hydrophobicity_field";
        case HydrophobicityScale::Eisenberg:
            return "hydrophobicity_field_eisenberg";
        case HydrophobicityScale::WimleyWhiteOctanol:
            return "hydrophobicity_field_wimley_white";
        case HydrophobicityScale::HoppWoods:
            return "hydrophobicity_field_hopp_woods";
    }
    fail<InvalidArgument>("hydrophobicity: unknown scale ", static_cast<int>(scale));
}

// ---------------------------------------------------------------------------------------------
// Entry points

std::vector<double> hydrophobicity(const Mesh& mesh, const Structure& structure,
                                   const HydrophobicityOptions& options) {
    std::vector<double> out;
    switch (options.mode) {
        case HydrophobicityMode::NearestAtom:
            compute(mesh, structure, options, &out, nullptr);
            return out;
        case HydrophobicityMode::Field:
            compute(mesh, structure, options, nullptr, &out);
            return out;
    }
    fail<InvalidArgument>("hydrophobicity: unknown mode ", static_cast<int>(options.mode));
}

void add_hydrophobicity_attributes(Mesh& mesh, const Structure& structure,
                                   const HydrophobicityOptions& options) {
    std::vector<double> nearest, field;
    compute(mesh, structure, options, &nearest, &field);
    auto put = [&](const std::string& name, std::vector<double>& values) {
        if (mesh.has_attribute(name)) mesh.remove_attribute(name);
        mesh.add_attribute(name, 1, ScalarType::Float64).data = std::move(values);
    };
    put(hydropathy_attribute_name(options.scale), nearest);
    put(hydrophobicity_field_attribute_name(options.scale), field);
}

}  // namespace molmra

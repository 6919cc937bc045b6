// The Hierarchy's small accessors, the option enums' names, and validate(): the complete
// structural check that read_hierarchy() runs on every file before the data is used.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <molmra/error.hpp>
#include <molmra/hierarchy.hpp>
#include <span>
#include <string>
#include <unordered_set>
#include <vector>

namespace molmra {

namespace {

std::string lower(std::string_view s) {
    std::string r(s);
    for (char& c : r) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return r;
}

/// The most components (sum of attribute widths) a hierarchy may have; bounds every
/// size computed from counts (rows * components) well inside 64 bits.
constexpr long long kMaxComponents = 1 << 16;

template <class T, class A>
std::size_t array_bytes(const std::vector<T, A>& v) {
    return v.size() * sizeof(T);
}

}  // namespace

std::string_view to_string(WeightScheme s) {
    switch (s) {
        case WeightScheme::Cotangent:
            return "cotangent";
        case WeightScheme::MeanValue:
            return "meanvalue";
        case WeightScheme::Uniform:
            return "uniform";
    }
    return "unknown";
}

std::string_view to_string(CollapseCost c) {
    switch (c) {
        case CollapseCost::Edge:
            return "edge";
        case CollapseCost::Quadric:
            return "quadric";
        case CollapseCost::Dihedral:
            return "dihedral";
    }
    return "unknown";
}

WeightScheme parse_weight_scheme(std::string_view s) {
    const std::string k = lower(s);
    if (k == "cotan" || k == "cotangent") return WeightScheme::Cotangent;
    if (k == "meanvalue" || k == "mean-value" || k == "mean_value") return WeightScheme::MeanValue;
    if (k == "uniform") return WeightScheme::Uniform;
    fail<InvalidArgument>("unknown weight scheme '", s, "' (expected cotan, meanvalue or uniform)");
}

CollapseCost parse_collapse_cost(std::string_view s) {
    const std::string k = lower(s);
    if (k == "edge") return CollapseCost::Edge;
    if (k == "quadric") return CollapseCost::Quadric;
    if (k == "dihedral") return CollapseCost::Dihedral;
    fail<InvalidArgument>("unknown collapse cost '", s, "' (expected edge, quadric or dihedral)");
}

int Hierarchy::num_components() const {
    int n = 0;
    for (const auto& a : attributes) n += a.width;
    return n;
}

Index Hierarchy::level_vertices(int k) const {
    if (k < 0 || k > num_levels())
        fail<InvalidArgument>("hierarchy: level ", k, " out of range 0..", num_levels());
    if (k == num_levels()) return static_cast<Index>(base_vertices.size());
    return static_cast<Index>(levels[k].rows.size());
}

int Hierarchy::component_offset(std::string_view name) const {
    int offset = 0;
    for (const auto& a : attributes) {
        if (a.name == name) return offset;
        offset += a.width;
    }
    fail<InvalidArgument>("hierarchy: no attribute '", name, "'");
}

// Counts the elements held (size(), not capacity()) of every array, so that the figure
// is deterministic: attribute names are not counted, nor the fixed-size structs.
std::size_t Hierarchy::memory_bytes() const {
    std::size_t n = array_bytes(base_vertices) + array_bytes(base_faces) + array_bytes(base_values);
    for (const Level& l : levels) {
        n += array_bytes(l.rows) + array_bytes(l.removed) + array_bytes(l.parent) +
             array_bytes(l.left) + array_bytes(l.right) + array_bytes(l.closed) +
             array_bytes(l.offsets) + array_bytes(l.ring) + array_bytes(l.weights) +
             array_bytes(l.scheme) + array_bytes(l.details);
    }
    return n;
}

// The checks are ordered so that nothing is allocated from a count before it is known to
// be consistent with data that is actually present: the only allocation sized by
// num_vertices (the membership map) happens after num_vertices has been matched against
// levels[0].rows.size() or base_vertices.size(). Everything is O(total size).
void validate(const Hierarchy& h, const std::string& source) {
    auto bad = [&](auto&&... parts) { fail<IoError>(source, ": ", parts...); };

    // Attributes.
    if (h.attributes.empty()) bad("no attributes (attribute 0 must be 'position' of width 3)");
    if (h.attributes[0].name != "position" || h.attributes[0].width != 3)
        bad("attribute 0 is '", h.attributes[0].name, "' of width ", h.attributes[0].width,
            ", must be 'position' of width 3");
    long long ncomp = 0;
    {
        std::unordered_set<std::string_view> names;
        for (std::size_t i = 0; i < h.attributes.size(); ++i) {
            const AttributeInfo& a = h.attributes[i];
            if (a.name.empty()) bad("attribute ", i, " has an empty name");
            if (a.width < 1 || a.width > 64)
                bad("attribute '", a.name, "' has width ", a.width, " (must be 1..64)");
            if (static_cast<unsigned>(a.type) > static_cast<unsigned>(ScalarType::Float64))
                bad("attribute '", a.name, "' has an invalid storage type ",
                    static_cast<unsigned>(a.type));
            if (!names.insert(a.name).second) bad("attribute name '", a.name, "' appears twice");
            ncomp += a.width;
            if (ncomp > kMaxComponents) bad("more than ", kMaxComponents, " components in total");
        }
    }
    const std::size_t nc = static_cast<std::size_t>(ncomp);
    if (static_cast<unsigned>(h.cost) > static_cast<unsigned>(CollapseCost::Dihedral))
        bad("invalid collapse cost ", static_cast<unsigned>(h.cost));
    if (static_cast<unsigned>(h.weights) > static_cast<unsigned>(WeightScheme::Uniform))
        bad("invalid weight scheme ", static_cast<unsigned>(h.weights));

    // Vertex count, before anything is sized by it.
    const Index n = h.num_vertices;
    if (!h.levels.empty()) {
        if (h.levels[0].rows.size() != n)
            bad("level 0 has ", h.levels[0].rows.size(), " rows but the hierarchy has ", n,
                " vertices");
    } else if (h.base_vertices.size() != n) {
        bad("no levels, and the base has ", h.base_vertices.size(),
            " vertices but the hierarchy has ", n);
    }

    // mark[v]: 0 = not a vertex of the current mesh, 1 = removed at this level, 2 = survivor
    // (or base vertex). Reset after each level by walking the rows, never by clearing all.
    enum : std::uint8_t { kAbsent = 0, kRemoved = 1, kSurvivor = 2 };
    std::vector<std::uint8_t> mark(n, kAbsent);

    for (std::size_t k = 0; k < h.levels.size(); ++k) {
        const Level& l = h.levels[k];
        auto lbad = [&](auto&&... parts) { bad("level ", k, ": ", parts...); };
        const std::size_t nrows = l.rows.size();
        const std::size_t nrem = l.removed.size();
        if (nrem > nrows) lbad("removes ", nrem, " vertices but has only ", nrows, " rows");
        if (l.parent.size() != nrem || l.left.size() != nrem || l.right.size() != nrem)
            lbad("split records have ", l.parent.size(), "/", l.left.size(), "/", l.right.size(),
                 " parent/left/right entries, expected ", nrem, " (one per removed vertex)");
        if (l.closed.size() != nrows) lbad(l.closed.size(), " closed flags for ", nrows, " rows");
        if (l.scheme.size() != nrows) lbad(l.scheme.size(), " weight schemes for ", nrows, " rows");
        if (l.offsets.size() != nrows + 1)
            lbad(l.offsets.size(), " ring offsets for ", nrows, " rows (expected rows + 1)");
        if (l.details.size() != nrows * nc)
            lbad(l.details.size(), " detail values, expected ", nrows * nc, " (", nrows, " rows x ",
                 nc, " components)");

        // Rows: in range and strictly increasing (hence unique); all marked survivors first.
        for (std::size_t i = 0; i < nrows; ++i) {
            const Index v = l.rows[i];
            if (v >= n) lbad("row ", i, " is vertex ", v, ", out of range (", n, " vertices)");
            if (i > 0 && l.rows[i - 1] >= v)
                lbad("rows are not strictly increasing (row ", i - 1, " is ", l.rows[i - 1],
                     ", row ", i, " is ", v, ")");
            mark[v] = kSurvivor;
        }
        // Removed vertices: rows of the level, each at most once.
        for (std::size_t i = 0; i < nrem; ++i) {
            const Index v = l.removed[i];
            if (v >= n || mark[v] == kAbsent)
                lbad("removed entry ", i, " is vertex ", v, ", which is not a row (vertex of M^", k,
                     ")");
            if (mark[v] == kRemoved) lbad("vertex ", v, " is removed twice");
            mark[v] = kRemoved;
        }

        // Vertex-split records.
        for (std::size_t i = 0; i < nrem; ++i) {
            const Index v = l.removed[i], p = l.parent[i], a = l.left[i], b = l.right[i];
            if (p >= n || mark[p] != kSurvivor)
                lbad("removed vertex ", v, " has parent ", p, ", which is not a surviving vertex");
            if (a >= n || mark[a] != kSurvivor)
                lbad("removed vertex ", v, " has left vertex ", a,
                     ", which is not a surviving vertex");
            if (a == p) lbad("removed vertex ", v, " has left vertex equal to its parent ", p);
            if (b != kInvalid) {
                if (b >= n || mark[b] == kAbsent)
                    lbad("removed vertex ", v, " has right vertex ", b,
                         ", which is not a vertex of M^", k);
                if (b == v || b == p || b == a)
                    lbad("removed vertex ", v, " has right vertex ", b,
                         " equal to itself, its parent or its left vertex");
            }
        }

        // Flags, schemes, CSR offsets and rings.
        for (std::size_t i = 0; i < nrows; ++i) {
            if (l.closed[i] > 1)
                lbad("row ", i, " has closed flag ", static_cast<unsigned>(l.closed[i]),
                     " (must be 0 or 1)");
            if (l.scheme[i] > static_cast<std::uint8_t>(WeightScheme::Uniform))
                lbad("row ", i, " has weight scheme ", static_cast<unsigned>(l.scheme[i]),
                     " (must be 0, 1 or 2)");
        }
        if (l.offsets[0] != 0) lbad("ring offsets start at ", l.offsets[0], ", not 0");
        for (std::size_t i = 0; i < nrows; ++i)
            if (l.offsets[i + 1] < l.offsets[i])
                lbad("ring offsets decrease at row ", i, " (", l.offsets[i], " then ",
                     l.offsets[i + 1], ")");
        if (l.offsets[nrows] != l.ring.size())
            lbad("ring offsets end at ", l.offsets[nrows], " but the ring has ", l.ring.size(),
                 " entries");
        if (l.weights.size() != l.ring.size())
            lbad(l.weights.size(), " weights for ", l.ring.size(), " ring entries");
        for (std::size_t i = 0; i < nrows; ++i) {
            const Index v = l.rows[i];
            for (std::uint32_t j = l.offsets[i]; j < l.offsets[i + 1]; ++j) {
                const Index w = l.ring[j];
                if (w >= n)
                    lbad("ring entry ", j, " of vertex ", v, " is ", w, ", out of range (", n,
                         " vertices)");
                if (mark[w] == kAbsent)
                    lbad("ring entry ", j, " of vertex ", v, " is ", w, ", not a vertex of M^", k);
                if (w == v) lbad("ring entry ", j, " of vertex ", v, " is the vertex itself");
            }
        }
        for (std::size_t j = 0; j < l.weights.size(); ++j)
            if (!std::isfinite(l.weights[j]))
                lbad("weight ", j, " is not finite (", l.weights[j], ")");
        for (std::size_t j = 0; j < l.details.size(); ++j)
            if (!std::isfinite(l.details[j]))
                lbad("detail of vertex ", l.rows[j / nc], " component ", j % nc, " is not finite (",
                     l.details[j], ")");

        // The survivors (rows minus removed, in row order, hence increasing) are exactly the
        // vertices of M^{k+1} in order: the next level's rows, or the base vertices.
        const std::size_t nsurv = nrows - nrem;
        const bool last = k + 1 == h.levels.size();
        const std::span<const Index> next = last ? std::span<const Index>(h.base_vertices)
                                                 : std::span<const Index>(h.levels[k + 1].rows);
        if (next.size() != nsurv) {
            if (last) lbad(nsurv, " survivors but the base has ", next.size(), " vertices");
            lbad(nsurv, " survivors but level ", k + 1, " has ", next.size(), " rows");
        }
        for (std::size_t i = 0, j = 0; i < nrows; ++i) {
            const Index v = l.rows[i];
            if (mark[v] == kRemoved) continue;
            const Index w = next[j];
            if (w != v) {
                if (last)
                    lbad("the survivors of the last level are not the base vertices (survivor ", j,
                         " is ", v, ", base vertex ", j, " is ", w, ")");
                if (w >= n || mark[w] != kSurvivor)
                    lbad("level ", k + 1, " has vertex ", w, ", which is not a survivor of level ",
                         k);
                lbad("survivor ", j, " is vertex ", v, " but row ", j, " of level ", k + 1, " is ",
                     w, " (the survivors must equal the next level's rows, in order)");
            }
            ++j;
        }
        for (const Index v : l.rows) mark[v] = kAbsent;
    }

    // Base mesh.
    for (std::size_t i = 0; i < h.base_vertices.size(); ++i) {
        const Index v = h.base_vertices[i];
        if (v >= n) bad("base vertex ", i, " is ", v, ", out of range (", n, " vertices)");
        if (i > 0 && h.base_vertices[i - 1] >= v)
            bad("base vertices are not strictly increasing at ", i);
    }
    for (const Index v : h.base_vertices) mark[v] = kSurvivor;
    for (std::size_t f = 0; f < h.base_faces.size(); ++f) {
        const Face& face = h.base_faces[f];
        for (const Index v : face)
            if (v >= n || mark[v] != kSurvivor)
                bad("base face ", f, " uses vertex ", v, ", which is not a base vertex");
        if (face[0] == face[1] || face[1] == face[2] || face[0] == face[2])
            bad("base face ", f, " (", face[0], " ", face[1], " ", face[2], ") repeats a vertex");
    }
    for (const Index v : h.base_vertices) mark[v] = kAbsent;
    if (h.base_values.size() != h.base_vertices.size() * nc)
        bad(h.base_values.size(), " base values, expected ", h.base_vertices.size() * nc, " (",
            h.base_vertices.size(), " vertices x ", nc, " components)");
    for (std::size_t j = 0; j < h.base_values.size(); ++j)
        if (!std::isfinite(h.base_values[j]))
            bad("base value of vertex ", h.base_vertices[j / nc], " component ", j % nc,
                " is not finite (", h.base_values[j], ")");
}

}  // namespace molmra

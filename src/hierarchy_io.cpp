// The .mra hierarchy file format (docs/format.md): a fixed header, a section table with a
// CRC-32 per section, and little-endian sections. The reader checks every count against
// the bytes actually present before allocating, then runs validate().
#include <zlib.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <molmra/error.hpp>
#include <molmra/hierarchy.hpp>
#include <molmra/mesh_io.hpp>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "io_detail.hpp"

namespace molmra {

namespace {

static_assert(sizeof(double) == 8 && std::numeric_limits<double>::is_iec559 && sizeof(float) == 4 &&
                  std::numeric_limits<float>::is_iec559,
              "the .mra format stores IEEE doubles and floats");

constexpr char kMagic[8] = {'\x89', 'M', 'R', 'A', '\r', '\n', '\x1a', '\n'};
constexpr std::uint32_t kVersion = 2;
constexpr std::uint32_t kEndianMarker = 0x01020304u;
constexpr std::uint32_t kSwappedEndianMarker = 0x04030201u;
constexpr std::size_t kHeaderSize = 24;  // magic, version, endianness, section count, flags
constexpr std::size_t kEntrySize = 28;   // tag, offset, size, crc, reserved
constexpr std::size_t kMetaFixedSize = 24;
constexpr std::size_t kAttributeFixedSize = 12;
constexpr std::uint64_t kMaxComponents = 1 << 16;  // same bound as validate()

// The sections of version 2, in the order the writer emits them: the f64 arrays first, so
// that they start 8-byte aligned (the header plus a 10-entry table is 304 bytes, DETL is a
// multiple of 8 bytes, BASE's f64 values start 8 bytes into it), then the f32 weights and the
// 4-byte arrays.
enum Sec { kDetl, kBase, kWght, kRows, kSplt, kOffs, kRing, kLevl, kFlag, kMeta, kNumSections };
constexpr std::array<std::array<char, 4>, kNumSections> kTags = {{
    {'D', 'E', 'T', 'L'},
    {'B', 'A', 'S', 'E'},
    {'W', 'G', 'H', 'T'},
    {'R', 'O', 'W', 'S'},
    {'S', 'P', 'L', 'T'},
    {'O', 'F', 'F', 'S'},
    {'R', 'I', 'N', 'G'},
    {'L', 'E', 'V', 'L'},
    {'F', 'L', 'A', 'G'},
    {'M', 'E', 'T', 'A'},
}};

std::string tag_name(const char* t) {
    std::string s;
    for (int i = 0; i < 4; ++i) {
        const unsigned char c = static_cast<unsigned char>(t[i]);
        if (std::isprint(c) && c != '\\') {
            s += static_cast<char>(c);
        } else {
            static constexpr char hex[] = "0123456789abcdef";
            s += "\\x";
            s += hex[c >> 4];
            s += hex[c & 15];
        }
    }
    return s;
}

std::string tag_name(Sec s) {
    return tag_name(kTags[s].data());
}

// Extends a CRC-32 by @p size bytes (zlib's crc32() takes 32-bit lengths: large buffers
// go in chunks).
uLong crc_extend(uLong crc, const char* data, std::size_t size) {
    const auto* p = reinterpret_cast<const Bytef*>(data);
    while (size > 0) {
        const std::size_t chunk = std::min<std::size_t>(size, 1u << 30);
        crc = crc32(crc, p, static_cast<uInt>(chunk));
        p += chunk;
        size -= chunk;
    }
    return crc;
}

std::uint32_t crc_of(const char* data, std::size_t size) {
    return static_cast<std::uint32_t>(crc_extend(crc32(0L, Z_NULL, 0), data, size));
}

// ---------------------------------------------------------------------------------------
// Little-endian encoding.

template <class T>
void store_le(char* out, T v) {
    using U = std::conditional_t<
        sizeof(T) == 8, std::uint64_t,
        std::conditional_t<sizeof(T) == 4, std::uint32_t,
                           std::conditional_t<sizeof(T) == 2, std::uint16_t, std::uint8_t>>>;
    U u = std::bit_cast<U>(v);
    for (std::size_t i = 0; i < sizeof(T); ++i) {
        out[i] = static_cast<char>(static_cast<unsigned char>(u & 0xffu));
        if constexpr (sizeof(T) > 1) u = static_cast<U>(u >> 8);
    }
}

template <class T>
T load_le(const char* in) {
    using U = std::conditional_t<
        sizeof(T) == 8, std::uint64_t,
        std::conditional_t<sizeof(T) == 4, std::uint32_t,
                           std::conditional_t<sizeof(T) == 2, std::uint16_t, std::uint8_t>>>;
    U u = 0;
    for (std::size_t i = sizeof(T); i-- > 0;)
        u = static_cast<U>((u << 8) | static_cast<unsigned char>(in[i]));
    return std::bit_cast<T>(u);
}

/// Emits little-endian values through @p emit in pieces (small values are gathered in a
/// buffer, large arrays go out directly) and computes the CRC-32 of each section.
class Writer {
public:
    using Emit = std::function<void(const char*, std::size_t)>;
    explicit Writer(Emit emit) : emit_(std::move(emit)) { buf_.reserve(kBufferSize); }

    void append(const char* p, std::size_t n) {
        if (n >= kBufferSize / 4) {
            flush();  // what is buffered goes first
            crc_ = crc_extend(crc_, p, n);
            emit_(p, n);
        } else {
            if (buf_.size() + n > kBufferSize) flush();
            buf_.insert(buf_.end(), p, p + n);
        }
        size_ += n;
    }
    template <class T>
    void put(T v) {
        char b[sizeof(T)];
        store_le(b, v);
        append(b, sizeof(T));
    }
    void put_bytes(std::string_view s) { append(s.data(), s.size()); }
    template <class T, class A>
    void put_array(const std::vector<T, A>& v) {
        if constexpr (std::endian::native == std::endian::little) {
            append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
        } else {
            for (const T& x : v) put(x);
        }
    }
    /// Bytes appended so far.
    std::size_t size() const { return size_; }
    /// Starts a section: the CRC restarts.
    void begin_section() {
        flush();
        crc_ = crc32(0L, Z_NULL, 0);
    }
    /// The CRC-32 of the bytes appended since begin_section().
    std::uint32_t end_section() {
        flush();
        return static_cast<std::uint32_t>(crc_);
    }
    /// Emits the buffered bytes.
    void flush() {
        if (buf_.empty()) return;
        crc_ = crc_extend(crc_, buf_.data(), buf_.size());
        emit_(buf_.data(), buf_.size());
        buf_.clear();
    }

private:
    static constexpr std::size_t kBufferSize = std::size_t{1} << 20;
    Emit emit_;
    std::vector<char> buf_;
    std::size_t size_ = 0;
    uLong crc_ = 0;
};

/// Reads little-endian values from one section; every read is bounds-checked (the counts
/// are checked against the section size up front, so a failure here is an internal bug or
/// a corrupt file caught early).
class Reader {
public:
    Reader(const std::string& source, std::string tag, std::string_view data)
        : source_(source), tag_(std::move(tag)), data_(data) {}

    std::size_t remaining() const { return data_.size() - pos_; }

    void need(std::size_t bytes) const {
        if (bytes > remaining())
            fail<IoError>(source_, ": section ", tag_, " is truncated (needs ", bytes,
                          " more bytes at offset ", pos_, ", has ", remaining(), ")");
    }
    template <class T>
    T get() {
        need(sizeof(T));
        const T v = load_le<T>(data_.data() + pos_);
        pos_ += sizeof(T);
        return v;
    }
    std::string get_string(std::size_t len) {
        need(len);
        std::string s(data_.substr(pos_, len));
        pos_ += len;
        return s;
    }
    /// Reads @p count values into @p v (resized); the size is checked before allocating.
    template <class T, class A>
    void get_array(std::vector<T, A>& v, std::size_t count) {
        if (count > remaining() / sizeof(T)) need(std::numeric_limits<std::size_t>::max());
        v.resize(count);
        if constexpr (std::endian::native == std::endian::little) {
            if (count) std::memcpy(v.data(), data_.data() + pos_, count * sizeof(T));
            pos_ += count * sizeof(T);
        } else {
            for (auto& x : v) x = get<T>();
        }
    }
    void expect_end() const {
        if (remaining() != 0)
            fail<IoError>(source_, ": section ", tag_, " has ", remaining(),
                          " unexpected trailing bytes (file corrupt)");
    }

private:
    const std::string& source_;
    std::string tag_;
    std::string_view data_;
    std::size_t pos_ = 0;
};

// Checked size arithmetic for sizes computed from untrusted counts.
struct SizeCalc {
    const std::string& source;
    const char* what;
    std::uint64_t mul(std::uint64_t a, std::uint64_t b) const {
        std::uint64_t r = 0;
        if (__builtin_mul_overflow(a, b, &r)) overflow();
        return r;
    }
    std::uint64_t add(std::uint64_t a, std::uint64_t b) const {
        std::uint64_t r = 0;
        if (__builtin_add_overflow(a, b, &r)) overflow();
        return r;
    }
    [[noreturn]] void overflow() const {
        fail<IoError>(source, ": section ", what, ": counts overflow (file corrupt)");
    }
};

void expect_size(const std::string& source, Sec s, std::uint64_t actual, std::uint64_t expected) {
    if (actual < expected)
        fail<IoError>(source, ": section ", tag_name(s), " is truncated: its counts need ",
                      expected, " bytes, it has ", actual);
    if (actual > expected)
        fail<IoError>(source, ": section ", tag_name(s), " has ", actual,
                      " bytes, its counts need ", expected, " (file corrupt)");
}

template <class T>
std::uint32_t to_u32(const std::string& what, T v) {
    if (static_cast<std::uint64_t>(v) > std::numeric_limits<std::uint32_t>::max())
        fail<IoError>("serialize_hierarchy: ", what, " (", v,
                      ") does not fit the 32-bit field of the file format");
    return static_cast<std::uint32_t>(v);
}

// ---------------------------------------------------------------------------------------
// Writing. Precondition: validate(h) passed (so rows, ring sizes etc. fit 32 bits).

// The size of the file of @p h: header, table and sections (as serialize_valid() emits them).
std::size_t file_size(const Hierarchy& h) {
    std::size_t size = kHeaderSize + kNumSections * kEntrySize + kMetaFixedSize;
    for (const auto& a : h.attributes) size += kAttributeFixedSize + a.name.size();
    size += 8 + h.base_values.size() * 8 + h.base_vertices.size() * 4 + h.base_faces.size() * 12;
    size += h.levels.size() * 12;
    for (const Level& l : h.levels)
        size += l.rows.size() * 4 + l.removed.size() * 16 + l.rows.size() * 2 +
                l.offsets.size() * 4 + l.ring.size() * 8 + l.details.size() * 8;
    return size;
}

// Emits the file through @p w: header, a zeroed section table, the sections. Returns the
// table, which the caller writes at offset kHeaderSize (the sections' CRCs are known only
// after they are emitted).
std::string serialize_valid(const Hierarchy& h, Writer& w) {
    const std::size_t nc = static_cast<std::size_t>(h.num_components());
    w.append(kMagic, sizeof kMagic);
    w.put<std::uint32_t>(kVersion);
    w.put<std::uint32_t>(kEndianMarker);
    w.put<std::uint32_t>(kNumSections);
    w.put<std::uint32_t>(0);  // flags
    std::string table(kNumSections * kEntrySize, '\0');
    w.put_bytes(table);

    for (int s = 0; s < kNumSections; ++s) {
        const std::size_t start = w.size();
        w.begin_section();
        switch (static_cast<Sec>(s)) {
            case kMeta:
                w.put<std::uint32_t>(h.num_vertices);
                w.put<std::uint32_t>(to_u32("number of levels", h.levels.size()));
                w.put<std::uint32_t>(static_cast<std::uint32_t>(nc));
                w.put<std::uint32_t>(static_cast<std::uint32_t>(h.cost));
                w.put<std::uint32_t>(static_cast<std::uint32_t>(h.weights));
                w.put<std::uint32_t>(to_u32("number of attributes", h.attributes.size()));
                for (const auto& a : h.attributes) {
                    w.put<std::uint32_t>(static_cast<std::uint32_t>(a.width));
                    w.put<std::uint32_t>(static_cast<std::uint32_t>(a.type));
                    w.put<std::uint32_t>(to_u32("attribute name length", a.name.size()));
                    w.put_bytes(a.name);
                }
                break;
            case kBase:
                w.put<std::uint32_t>(static_cast<std::uint32_t>(h.base_vertices.size()));
                w.put<std::uint32_t>(to_u32("number of base faces", h.base_faces.size()));
                w.put_array(h.base_values);
                w.put_array(h.base_vertices);
                for (const Face& f : h.base_faces)
                    for (const Index v : f) w.put<std::uint32_t>(v);
                break;
            case kLevl:
                for (const Level& l : h.levels) {
                    w.put<std::uint32_t>(static_cast<std::uint32_t>(l.rows.size()));
                    w.put<std::uint32_t>(static_cast<std::uint32_t>(l.removed.size()));
                    w.put<std::uint32_t>(static_cast<std::uint32_t>(l.ring.size()));
                }
                break;
            case kRows:
                for (const Level& l : h.levels) w.put_array(l.rows);
                break;
            case kSplt:
                for (const Level& l : h.levels)
                    for (std::size_t i = 0; i < l.removed.size(); ++i) {
                        w.put<std::uint32_t>(l.removed[i]);
                        w.put<std::uint32_t>(l.parent[i]);
                        w.put<std::uint32_t>(l.left[i]);
                        w.put<std::uint32_t>(l.right[i]);
                    }
                break;
            case kFlag:
                for (const Level& l : h.levels)
                    for (std::size_t i = 0; i < l.rows.size(); ++i) {
                        w.put<std::uint8_t>(l.closed[i]);
                        w.put<std::uint8_t>(l.scheme[i]);
                    }
                break;
            case kOffs:
                for (const Level& l : h.levels) w.put_array(l.offsets);
                break;
            case kRing:
                for (const Level& l : h.levels) w.put_array(l.ring);
                break;
            case kWght:
                for (const Level& l : h.levels) w.put_array(l.weights);
                break;
            case kDetl:
                for (const Level& l : h.levels) w.put_array(l.details);
                break;
            case kNumSections:
                break;
        }
        const std::uint32_t crc = w.end_section();
        const std::size_t size = w.size() - start;
        char* e = table.data() + static_cast<std::size_t>(s) * kEntrySize;
        std::memcpy(e, kTags[s].data(), 4);
        store_le<std::uint64_t>(e + 4, start);
        store_le<std::uint64_t>(e + 12, size);
        store_le<std::uint32_t>(e + 20, crc);
        store_le<std::uint32_t>(e + 24, 0);
    }
    return table;
}

}  // namespace

namespace {
// The file's bytes in memory, of a hierarchy already validated.
std::string serialize_validated(const Hierarchy& h) {
    std::string out;
    out.reserve(file_size(h));
    Writer w([&](const char* p, std::size_t n) { out.append(p, n); });
    const std::string table = serialize_valid(h, w);
    w.flush();
    out.replace(kHeaderSize, table.size(), table);
    if (out.size() != file_size(h))
        fail<IoError>("serialize_hierarchy: internal error: ", out.size(), " bytes written, ",
                      file_size(h), " expected");
    return out;
}
}  // namespace

std::string serialize_hierarchy(const Hierarchy& h) {
    validate(h, "serialize_hierarchy");
    return serialize_validated(h);
}

void write_hierarchy(const std::string& path, const Hierarchy& h) {
    validate(h, path);
    if (io_detail::ends_with_ci(path, ".gz")) {
        // gzip cannot go back to write the table after the data: the file is made in memory.
        const std::string bytes = serialize_validated(h);
        io_detail::write_streamed(
            path, [&](const io_detail::ByteSink& sink) { sink(bytes.data(), bytes.size()); });
        return;
    }
    // Streamed to the file: no second copy of the hierarchy in memory.
    AtomicFile file(path);
    Writer w([&](const char* p, std::size_t n) { file.append(p, n); });
    const std::string table = serialize_valid(h, w);
    w.flush();
    file.write_at(kHeaderSize, table.data(), table.size());
    file.commit();
}

// ---------------------------------------------------------------------------------------
// Reading.

namespace {

Hierarchy parse_image(std::string_view bytes, const std::string& source) {
    const std::size_t file_size = bytes.size();
    const char* base = bytes.data();

    // Header.
    {
        const std::size_t m = std::min(file_size, sizeof kMagic);
        if (std::memcmp(base, kMagic, m) != 0) {
            if (file_size >= 5 && std::memcmp(base, "\x89MRA\n", 5) == 0)
                fail<IoError>(
                    source,
                    ": not a valid molmra hierarchy file: its line endings were converted "
                    "(text-mode transfer?)");
            fail<IoError>(source, ": not a molmra hierarchy file (bad magic bytes)");
        }
    }
    if (file_size < kHeaderSize)
        fail<IoError>(source, ": truncated: ", file_size, " bytes, shorter than the ", kHeaderSize,
                      "-byte header");
    const std::uint32_t marker = load_le<std::uint32_t>(base + 12);
    if (marker == kSwappedEndianMarker)
        fail<IoError>(source, ": written big-endian, not supported");
    if (marker != kEndianMarker) fail<IoError>(source, ": bad endianness marker (file corrupt)");
    const std::uint32_t version = load_le<std::uint32_t>(base + 8);
    if (version > kVersion)
        fail<IoError>(source, ": version ", version, " is newer than this molmra supports (",
                      kVersion, ")");
    if (version == 0) fail<IoError>(source, ": invalid version 0 (file corrupt)");
    if (version < kVersion)
        fail<IoError>(source, ": version ", version,
                      " (double-precision weights, written before 2026-12-18) is no longer read;"
                      " decompose the mesh again to write version ",
                      kVersion);
    const std::uint32_t nsections = load_le<std::uint32_t>(base + 16);
    const std::uint32_t flags = load_le<std::uint32_t>(base + 20);
    if (flags != 0)
        fail<IoError>(source, ": unsupported header flags 0x", std::hex, flags, " (file corrupt?)");
    const std::uint64_t table_end = kHeaderSize + std::uint64_t{nsections} * kEntrySize;
    if (table_end > file_size)
        fail<IoError>(source, ": truncated: the section table of ", nsections,
                      " entries ends at byte ", table_end, ", the file has ", file_size);

    // Section table.
    std::array<std::string_view, kNumSections> sec{};
    std::array<bool, kNumSections> found{};
    for (std::uint32_t i = 0; i < nsections; ++i) {
        const char* e = base + kHeaderSize + std::size_t{i} * kEntrySize;
        const std::string name = tag_name(e);
        const std::uint64_t offset = load_le<std::uint64_t>(e + 4);
        const std::uint64_t size = load_le<std::uint64_t>(e + 12);
        const std::uint32_t crc = load_le<std::uint32_t>(e + 20);
        const std::uint32_t reserved = load_le<std::uint32_t>(e + 24);
        if (reserved != 0)
            fail<IoError>(source, ": section table entry ", i, " (", name,
                          "): reserved field is not zero (file corrupt)");
        if (offset < table_end && size > 0)
            fail<IoError>(source, ": section ", name, " at offset ", offset,
                          " overlaps the header or section table (file corrupt)");
        if (offset > file_size || size > file_size - offset)
            fail<IoError>(source, ": section ", name, " (offset ", offset, ", ", size,
                          " bytes) extends past the end of the ", file_size,
                          "-byte file (truncated)");
        const char* data = base + offset;
        if (crc_of(data, static_cast<std::size_t>(size)) != crc)
            fail<IoError>(source, ": section ", name, " checksum mismatch (file corrupt)");
        for (int s = 0; s < kNumSections; ++s)
            if (std::memcmp(e, kTags[s].data(), 4) == 0) {
                if (found[s])
                    fail<IoError>(source, ": duplicate section ", name, " (file corrupt)");
                found[s] = true;
                sec[s] = std::string_view(data, static_cast<std::size_t>(size));
            }
        // Unknown sections are skipped (written by a newer molmra; still checksummed).
    }
    for (int s = 0; s < kNumSections; ++s)
        if (!found[s])
            fail<IoError>(source, ": missing section ", tag_name(static_cast<Sec>(s)),
                          " (file corrupt)");

    Hierarchy h;

    // META.
    std::uint32_t nlevels = 0;
    std::size_t nc = 0;
    {
        Reader r(source, "META", sec[kMeta]);
        r.need(kMetaFixedSize);
        h.num_vertices = r.get<std::uint32_t>();
        nlevels = r.get<std::uint32_t>();
        const std::uint32_t ncomp = r.get<std::uint32_t>();
        const std::uint32_t cost = r.get<std::uint32_t>();
        const std::uint32_t weights = r.get<std::uint32_t>();
        const std::uint32_t nattr = r.get<std::uint32_t>();
        if (cost > static_cast<std::uint32_t>(CollapseCost::Dihedral))
            fail<IoError>(source, ": invalid collapse cost ", cost, " (file corrupt)");
        if (weights > static_cast<std::uint32_t>(WeightScheme::Uniform))
            fail<IoError>(source, ": invalid weight scheme ", weights, " (file corrupt)");
        h.cost = static_cast<CollapseCost>(cost);
        h.weights = static_cast<WeightScheme>(weights);
        if (nattr > r.remaining() / kAttributeFixedSize)
            fail<IoError>(source, ": section META is truncated: ", nattr,
                          " attributes need at least ", std::uint64_t{nattr} * kAttributeFixedSize,
                          " bytes, ", r.remaining(), " remain");
        h.attributes.reserve(nattr);
        std::uint64_t sum = 0;
        for (std::uint32_t a = 0; a < nattr; ++a) {
            AttributeInfo info;
            const std::uint32_t width = r.get<std::uint32_t>();
            const std::uint32_t type = r.get<std::uint32_t>();
            const std::uint32_t len = r.get<std::uint32_t>();
            if (width < 1 || width > 64)
                fail<IoError>(source, ": attribute ", a, " has width ", width, " (must be 1..64)");
            if (type > static_cast<std::uint32_t>(ScalarType::Float64))
                fail<IoError>(source, ": attribute ", a, " has an invalid storage type ", type);
            info.width = static_cast<int>(width);
            info.type = static_cast<ScalarType>(type);
            info.name = r.get_string(len);
            sum += width;
            h.attributes.push_back(std::move(info));
        }
        r.expect_end();
        if (sum != ncomp)
            fail<IoError>(source, ": META says ", ncomp,
                          " components but the attribute widths add up to ", sum,
                          " (file corrupt)");
        if (sum > kMaxComponents)
            fail<IoError>(source, ": more than ", kMaxComponents, " components");
        nc = static_cast<std::size_t>(sum);
    }

    // LEVL: per-level counts, checked against the section size before anything is sized by them.
    expect_size(source, kLevl, sec[kLevl].size(), std::uint64_t{nlevels} * 12);
    struct Counts {
        std::uint32_t rows, removed, nnz;
    };
    std::vector<Counts> counts(nlevels);
    std::uint64_t total_rows = 0, total_removed = 0, total_nnz = 0;
    {
        Reader r(source, "LEVL", sec[kLevl]);
        const SizeCalc c{source, "LEVL"};
        for (auto& cnt : counts) {
            cnt.rows = r.get<std::uint32_t>();
            cnt.removed = r.get<std::uint32_t>();
            cnt.nnz = r.get<std::uint32_t>();
            if (cnt.removed > cnt.rows)
                fail<IoError>(source, ": level ", &cnt - counts.data(), " removes ", cnt.removed,
                              " vertices but has only ", cnt.rows, " rows (file corrupt)");
            total_rows = c.add(total_rows, cnt.rows);
            total_removed = c.add(total_removed, cnt.removed);
            total_nnz = c.add(total_nnz, cnt.nnz);
        }
    }

    // Every data section's size must match the counts exactly; only then is anything allocated.
    {
        const SizeCalc c{source, "LEVL"};
        expect_size(source, kRows, sec[kRows].size(), c.mul(total_rows, 4));
        expect_size(source, kSplt, sec[kSplt].size(), c.mul(total_removed, 16));
        expect_size(source, kFlag, sec[kFlag].size(), c.mul(total_rows, 2));
        expect_size(source, kOffs, sec[kOffs].size(), c.mul(c.add(total_rows, nlevels), 4));
        expect_size(source, kRing, sec[kRing].size(), c.mul(total_nnz, 4));
        expect_size(source, kWght, sec[kWght].size(), c.mul(total_nnz, 4));
        expect_size(source, kDetl, sec[kDetl].size(), c.mul(c.mul(total_rows, nc), 8));
    }

    // BASE.
    {
        Reader r(source, "BASE", sec[kBase]);
        r.need(8);
        const std::uint32_t nbv = r.get<std::uint32_t>();
        const std::uint32_t nbf = r.get<std::uint32_t>();
        const SizeCalc c{source, "BASE"};
        const std::uint64_t need =
            c.add(c.add(8, c.mul(c.mul(nbv, nc), 8)), c.add(c.mul(nbv, 4), c.mul(nbf, 12)));
        expect_size(source, kBase, sec[kBase].size(), need);
        r.get_array(h.base_values, static_cast<std::size_t>(nbv) * nc);
        r.get_array(h.base_vertices, nbv);
        std::vector<std::uint32_t> faces;
        r.get_array(faces, std::size_t{nbf} * 3);
        h.base_faces.resize(nbf);
        for (std::size_t f = 0; f < nbf; ++f)
            h.base_faces[f] = {faces[3 * f], faces[3 * f + 1], faces[3 * f + 2]};
        r.expect_end();
    }

    // Level data, concatenated over levels in each section.
    h.levels.resize(nlevels);
    Reader rows(source, "ROWS", sec[kRows]), splt(source, "SPLT", sec[kSplt]),
        flag(source, "FLAG", sec[kFlag]), offs(source, "OFFS", sec[kOffs]),
        ring(source, "RING", sec[kRing]), wght(source, "WGHT", sec[kWght]),
        detl(source, "DETL", sec[kDetl]);
    for (std::size_t k = 0; k < nlevels; ++k) {
        Level& l = h.levels[k];
        const Counts& cnt = counts[k];
        rows.get_array(l.rows, cnt.rows);
        std::vector<std::uint32_t> records;
        splt.get_array(records, std::size_t{cnt.removed} * 4);
        l.removed.resize(cnt.removed);
        l.parent.resize(cnt.removed);
        l.left.resize(cnt.removed);
        l.right.resize(cnt.removed);
        for (std::size_t i = 0; i < cnt.removed; ++i) {
            l.removed[i] = records[4 * i];
            l.parent[i] = records[4 * i + 1];
            l.left[i] = records[4 * i + 2];
            l.right[i] = records[4 * i + 3];
        }
        std::vector<std::uint8_t> fl;
        flag.get_array(fl, std::size_t{cnt.rows} * 2);
        l.closed.resize(cnt.rows);
        l.scheme.resize(cnt.rows);
        for (std::size_t i = 0; i < cnt.rows; ++i) {
            l.closed[i] = fl[2 * i];
            l.scheme[i] = fl[2 * i + 1];
        }
        offs.get_array(l.offsets, std::size_t{cnt.rows} + 1);
        ring.get_array(l.ring, cnt.nnz);
        wght.get_array(l.weights, cnt.nnz);
        detl.get_array(l.details, std::size_t{cnt.rows} * nc);
    }
    for (const Reader* r : {&rows, &splt, &flag, &offs, &ring, &wght, &detl}) r->expect_end();

    validate(h, source);
    return h;
}

}  // namespace

Hierarchy parse_hierarchy(const std::string& bytes, const std::string& source) {
    return parse_image(bytes, source);
}

Hierarchy read_hierarchy(const std::string& path) {
    // An uncompressed file is parsed in place from a mapping (no copy of the file).
    if (const auto mapped = io_detail::MappedFile::open(path))
        return parse_image(mapped->view(), path);
    return parse_image(read_file_bytes(path), path);
}

}  // namespace molmra

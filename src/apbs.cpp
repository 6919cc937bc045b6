// Poisson-Boltzmann electrostatics through pdb2pqr and APBS: a private working folder, the
// structure written for pdb2pqr, an APBS input written by molmra (grid from the mesh and the
// atoms), both programs run without a shell (posix_spawn), pot.dx read and sampled at the
// vertices. docs/properties_apbs_maps.md.

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <molmra/apbs.hpp>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/volume_map.hpp>
#include <sstream>
#include <string>
#include <string_view>
#include <thread>
#include <unordered_map>
#include <vector>

extern char** environ;

namespace molmra {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
    return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string errno_text(int e) {
    return std::strerror(e);
}

// ---- Options ------------------------------------------------------------------------

void check_options(const ApbsOptions& o) {
    const auto in = [](double v, double lo, double hi) { return v >= lo && v <= hi; };
    if (o.pdb2pqr.empty()) fail<InvalidArgument>("apbs: ApbsOptions::pdb2pqr is empty");
    if (o.apbs.empty()) fail<InvalidArgument>("apbs: ApbsOptions::apbs is empty");
    if (o.force_field.empty() || o.force_field.find_first_of(" \t\n=") != std::string::npos)
        fail<InvalidArgument>("apbs: bad force field '", o.force_field, "'");
    if (!in(o.ionic_strength, 0.0, 10.0))
        fail<InvalidArgument>("apbs: ionic strength ", o.ionic_strength,
                              " mol/L is not in [0, 10]");
    if (!in(o.grid_spacing, 0.1, 5.0))
        fail<InvalidArgument>("apbs: grid spacing ", o.grid_spacing,
                              " Angstrom is not in [0.1, 5]");
    if (!in(o.fine_margin, 2.0, 1000.0))
        fail<InvalidArgument>("apbs: fine margin ", o.fine_margin, " Angstrom is not in [2, 1000]");
    if (!in(o.coarse_factor, 1.0, 100.0))
        fail<InvalidArgument>("apbs: coarse factor ", o.coarse_factor, " is not in [1, 100]");
    if (!in(o.solute_dielectric, 1.0, 1e6) || !in(o.solvent_dielectric, 1.0, 1e6))
        fail<InvalidArgument>("apbs: dielectric constants must be >= 1 (solute ",
                              o.solute_dielectric, ", solvent ", o.solvent_dielectric, ")");
    if (!in(o.temperature, 1e-3, 1e5))
        fail<InvalidArgument>("apbs: temperature ", o.temperature, " K must be > 0");
    if (!in(o.solvent_radius, 0.0, 100.0))
        fail<InvalidArgument>("apbs: solvent radius ", o.solvent_radius,
                              " Angstrom is not in [0, 100]");
    if (!(o.max_memory_bytes >= 0.0) || !std::isfinite(o.max_memory_bytes))
        fail<InvalidArgument>("apbs: max_memory_bytes must be >= 0");
    if (!(o.timeout_seconds >= 0.0) || !std::isfinite(o.timeout_seconds))
        fail<InvalidArgument>("apbs: timeout_seconds must be >= 0");
    if (o.threads < 0) fail<InvalidArgument>("apbs: threads must be >= 0");
    if (!in(o.sample_offset, -10.0, 10.0))
        fail<InvalidArgument>("apbs: sample offset ", o.sample_offset,
                              " Angstrom is not in [-10, 10]");
}

/// Unit outward vertex normals (area-weighted face normals) of @p mesh, after checking
/// positions; empty when @p needed is false.
std::vector<Vec3> checked_vertex_normals(const Mesh& mesh, bool needed) {
    const Index nv = mesh.num_vertices();
    for (Index v = 0; v < nv; ++v) {
        const Vec3 p = mesh.position(v);
        if (!(std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z())))
            fail<InvalidArgument>("apbs: mesh vertex ", v, " has a non-finite position");
    }
    if (!needed) return {};
    std::vector<Vec3> normal = vertex_normals(mesh);
    for (Index v = 0; v < nv; ++v)
        if (normal[v].squaredNorm() == 0.0)
            fail<InvalidArgument>("apbs: sample_offset needs vertex normals, but vertex ", v,
                                  " is used by no face of non-zero area");
    return normal;
}

/// Distance from a point to the nearest atom sphere surface (negative inside a sphere), or
/// a positive number when no sphere is within the largest radius: a hash grid of the atoms.
class AtomSpheres {
public:
    explicit AtomSpheres(const std::vector<Atom>& atoms) : atoms_(atoms) {
        for (const Atom& a : atoms) rmax_ = std::max(rmax_, a.radius);
        cell_ = std::max(rmax_, 0.5);
        for (std::size_t i = 0; i < atoms.size(); ++i)
            cells_[key(cell_of(atoms[i].position))].push_back(static_cast<std::uint32_t>(i));
    }
    double clearance(const Vec3& p) const {
        const std::array<long long, 3> c = cell_of(p);
        double best = cell_;  // nothing within cell_ >= rmax_: outside every sphere
        for (long long dx = -1; dx <= 1; ++dx)
            for (long long dy = -1; dy <= 1; ++dy)
                for (long long dz = -1; dz <= 1; ++dz) {
                    const auto it = cells_.find(key({c[0] + dx, c[1] + dy, c[2] + dz}));
                    if (it == cells_.end()) continue;
                    for (const std::uint32_t i : it->second)
                        best = std::min(best, (atoms_[i].position - p).norm() - atoms_[i].radius);
                }
        return best;
    }

private:
    std::array<long long, 3> cell_of(const Vec3& p) const {
        return {static_cast<long long>(std::floor(p.x() / cell_)),
                static_cast<long long>(std::floor(p.y() / cell_)),
                static_cast<long long>(std::floor(p.z() / cell_))};
    }
    static std::uint64_t key(const std::array<long long, 3>& c) {
        const auto u = [](long long v) {
            return static_cast<std::uint64_t>(v + (1 << 20)) & 0x1fffff;
        };
        return u(c[0]) << 42 | u(c[1]) << 21 | u(c[2]);
    }
    const std::vector<Atom>& atoms_;
    double rmax_ = 0.0, cell_ = 0.5;
    std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> cells_;
};

/// The sample points: each vertex moved out along its normal by the largest of offset,
/// 3/4, 1/2, 1/4 of it (then 0) that is outside every atom sphere of the PQR; the one of
/// largest clearance if none is. Counts the points that did not get the full offset.
Mesh sample_points(const Mesh& mesh, const std::vector<Vec3>& normal, double offset,
                   const std::vector<Atom>& atoms, std::size_t& reduced) {
    const Index nv = mesh.num_vertices();
    Mesh pts;
    pts.resize_vertices(nv);
    reduced = 0;
    if (offset == 0.0) {
        pts.positions() = mesh.positions();
        return pts;
    }
    if (offset < 0.0) {  // inwards: no clearance to keep
        for (Index v = 0; v < nv; ++v) pts.set_position(v, mesh.position(v) + offset * normal[v]);
        return pts;
    }
    const AtomSpheres spheres(atoms);
    for (Index v = 0; v < nv; ++v) {
        const Vec3 x = mesh.position(v);
        Vec3 best = x;
        double best_clearance = -std::numeric_limits<double>::infinity();
        for (int step = 4; step >= 0; --step) {
            const Vec3 p = x + (offset * step / 4.0) * normal[v];
            const double c = spheres.clearance(p);
            if (c >= 0.0) {
                best = p;
                if (step != 4) ++reduced;
                break;
            }
            if (c > best_clearance) {
                best_clearance = c;
                best = p;
            }
            if (step == 0) ++reduced;
        }
        pts.set_position(v, best);
    }
    return pts;
}

void stage(const ApbsOptions& o, double fraction, std::string_view name) {
    if (o.progress && !o.progress(fraction, name)) fail<Cancelled>("apbs: cancelled (", name, ")");
}

// ---- Working folder ------------------------------------------------------------------

/// A private folder (mkdtemp: mode 0700) removed with everything in it on destruction
/// unless kept.
class TempDir {
public:
    TempDir(const std::string& parent, bool keep) : keep_(keep) {
        std::string base = parent;
        if (base.empty()) {
            const char* t = std::getenv("TMPDIR");
            base = t && *t ? t : "/tmp";
        }
        std::error_code ec;
        const std::filesystem::path abs = std::filesystem::absolute(base, ec);
        if (!ec) base = abs.string();
        std::string tmpl = base + "/molmra-apbs-XXXXXX";
        if (!::mkdtemp(tmpl.data()))
            fail<IoError>(base, ": cannot create a temporary folder: ", errno_text(errno));
        path_ = tmpl;
    }
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    ~TempDir() {
        if (keep_) return;
        std::error_code ec;
        std::filesystem::remove_all(path_, ec);
    }
    const std::string& path() const { return path_; }
    std::string file(std::string_view name) const { return path_ + "/" + std::string(name); }

private:
    std::string path_;
    bool keep_ = false;
};

// ---- Running programs ----------------------------------------------------------------

std::string shell_quote(const std::string& s) {
    const bool plain = !s.empty() && s.find_first_not_of(
                                         "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                         "0123456789_-+=./:,@%") == std::string::npos;
    if (plain) return s;
    std::string r = "'";
    for (const char c : s) {
        if (c == '\'')
            r += "'\\''";
        else
            r += c;
    }
    return r + "'";
}

std::string command_line(const std::vector<std::string>& argv) {
    std::string r;
    for (const std::string& a : argv) {
        if (!r.empty()) r += ' ';
        r += shell_quote(a);
    }
    return r;
}

/// The last @p max_lines non-blank lines of a file (its last 64 KiB), each indented.
std::string tail_lines(const std::string& path, std::size_t max_lines) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return {};
    in.seekg(0, std::ios::end);
    const std::streamoff size = in.tellg();
    const std::streamoff from = std::max<std::streamoff>(0, size - 65536);
    in.seekg(from);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::vector<std::string_view> lines;
    std::string_view rest = text;
    while (!rest.empty()) {
        const std::size_t nl = rest.find('\n');
        std::string_view l = rest.substr(0, nl);
        rest = nl == std::string_view::npos ? std::string_view() : rest.substr(nl + 1);
        while (!l.empty() && (l.back() == '\r' || l.back() == ' ' || l.back() == '\t'))
            l.remove_suffix(1);
        if (l.find_first_not_of(" \t") != std::string_view::npos) lines.push_back(l);
    }
    if (from > 0 && !lines.empty()) lines.erase(lines.begin());  // maybe a partial line
    const std::size_t b = lines.size() > max_lines ? lines.size() - max_lines : 0;
    std::string r;
    for (std::size_t i = b; i < lines.size(); ++i) {
        r += "\n  | ";
        r += std::string(lines[i].substr(0, 300));
    }
    return r;
}

/// The captured output of a run for error messages.
std::string output_tail(const std::string& out_file, const std::string& err_file) {
    const std::string err = tail_lines(err_file, 10), out = tail_lines(out_file, 10);
    std::string r;
    if (!err.empty()) r += "\nlast lines of its error output:" + err;
    if (!out.empty()) r += "\nlast lines of its output:" + out;
    if (r.empty()) r = "\n(it printed nothing)";
    return r;
}

/// Kills and reaps a child on destruction (exceptions while it runs).
struct ChildGuard {
    pid_t pid = -1;
    ~ChildGuard() {
        if (pid <= 0) return;
        ::kill(pid, SIGKILL);
        int st = 0;
        while (::waitpid(pid, &st, 0) < 0 && errno == EINTR) {
        }
    }
    /// SIGTERM, up to one second to exit, then SIGKILL; always reaps.
    void terminate() {
        if (pid <= 0) return;
        ::kill(pid, SIGTERM);
        int st = 0;
        for (int i = 0; i < 50; ++i) {
            const pid_t r = ::waitpid(pid, &st, WNOHANG);
            if (r == pid || (r < 0 && errno != EINTR)) {
                pid = -1;
                return;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
        ::kill(pid, SIGKILL);
        while (::waitpid(pid, &st, 0) < 0 && errno == EINTR) {
        }
        pid = -1;
    }
};

struct SpawnResources {
    posix_spawn_file_actions_t actions;
    posix_spawnattr_t attr;
    bool have_actions = false, have_attr = false;
    ~SpawnResources() {
        if (have_actions) posix_spawn_file_actions_destroy(&actions);
        if (have_attr) posix_spawnattr_destroy(&attr);
    }
};

/// Runs @p argv (argv[0] looked up on PATH unless it has a '/') in @p dir with stdin from
/// /dev/null and stdout, stderr to dir/<name>.out, dir/<name>.err. Returns the seconds it
/// took. Throws Error naming @p tool (what it is) for every failure.
double run_tool(const std::string& tool, const char* option_name, const char* package,
                std::vector<std::string> argv, const TempDir& dir, const std::string& name,
                const ApbsOptions& o, ApbsReport& report) {
    const std::string out_file = dir.file(name + ".out"), err_file = dir.file(name + ".err");
    std::string& prog = argv[0];
    if (prog.find('/') != std::string::npos && prog[0] != '/') {
        std::error_code ec;
        const std::filesystem::path abs = std::filesystem::absolute(prog, ec);
        if (!ec) prog = abs.string();  // the child runs in dir
    }
    const std::string shown = command_line(argv);
    report.commands.push_back(shown);
    log_message(o.log, LogLevel::Info,
                detail::concat(tool, ": running ", shown, " in ", dir.path()));

    SpawnResources res;
    if (posix_spawn_file_actions_init(&res.actions) != 0)
        fail<Error>(tool, ": posix_spawn_file_actions_init failed");
    res.have_actions = true;
    if (posix_spawnattr_init(&res.attr) != 0) fail<Error>(tool, ": posix_spawnattr_init failed");
    res.have_attr = true;
    int rc = posix_spawn_file_actions_addchdir_np(&res.actions, dir.path().c_str());
    if (rc == 0) rc = posix_spawn_file_actions_addopen(&res.actions, 0, "/dev/null", O_RDONLY, 0);
    if (rc == 0)
        rc = posix_spawn_file_actions_addopen(&res.actions, 1, out_file.c_str(),
                                              O_WRONLY | O_CREAT | O_TRUNC, 0600);
    if (rc == 0)
        rc = posix_spawn_file_actions_addopen(&res.actions, 2, err_file.c_str(),
                                              O_WRONLY | O_CREAT | O_TRUNC, 0600);
    sigset_t none, defaults;
    sigemptyset(&none);
    sigemptyset(&defaults);
    for (const int s : {SIGPIPE, SIGINT, SIGQUIT, SIGTERM, SIGHUP, SIGCHLD})
        sigaddset(&defaults, s);
    if (rc == 0) rc = posix_spawnattr_setsigmask(&res.attr, &none);
    if (rc == 0) rc = posix_spawnattr_setsigdefault(&res.attr, &defaults);
    if (rc == 0)
        rc = posix_spawnattr_setflags(&res.attr, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
    if (rc != 0) fail<Error>(tool, ": cannot prepare to run ", shown, ": ", errno_text(rc));

    std::vector<char*> cargv;
    for (std::string& a : argv) cargv.push_back(a.data());
    cargv.push_back(nullptr);

    ChildGuard child;
    const Clock::time_point t0 = Clock::now();
    rc = ::posix_spawnp(&child.pid, cargv[0], &res.actions, &res.attr, cargv.data(), environ);
    if (rc != 0) {
        child.pid = -1;
        if (rc == ENOENT)
            fail<Error>(tool, ": cannot run '", prog, "': program not found",
                        prog.find('/') == std::string::npos ? " on PATH" : "",
                        " (install the Debian package ", package,
                        ", or set ApbsOptions::", option_name, " to the program's path)");
        fail<Error>(tool, ": cannot run '", prog, "': ", errno_text(rc));
    }
    const bool poll = o.progress || o.timeout_seconds > 0.0;
    int status = 0;
    for (;;) {
        const pid_t r = ::waitpid(child.pid, &status, poll ? WNOHANG : 0);
        if (r == child.pid) break;
        if (r < 0) {
            if (errno == EINTR) continue;
            fail<Error>(tool, ": waitpid failed: ", errno_text(errno));
        }
        if (o.progress && !o.progress(0.0, name)) {
            child.terminate();
            fail<Cancelled>("apbs: cancelled while running ", tool);
        }
        if (o.timeout_seconds > 0.0 && seconds_since(t0) > o.timeout_seconds) {
            child.terminate();
            fail<Error>(tool, ": ", shown, " did not finish within ", o.timeout_seconds,
                        " s and was killed", output_tail(out_file, err_file));
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    child.pid = -1;
    const double secs = seconds_since(t0);
    if (WIFSIGNALED(status))
        fail<Error>(tool, ": ", shown, " was killed by signal ", WTERMSIG(status), " (",
                    strsignal(WTERMSIG(status)), ")", output_tail(out_file, err_file));
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
        fail<Error>(tool, ": ", shown, " failed with exit status ",
                    WIFEXITED(status) ? WEXITSTATUS(status) : -1, output_tail(out_file, err_file));
    log_message(o.log, LogLevel::Debug, detail::concat(tool, ": finished in ", secs, " s"));
    return secs;
}

// ---- Structure files -----------------------------------------------------------------

/// PDB ATOM/HETATM records (fixed columns, as pdb2pqr reads them) with TER between chains.
std::string pdb_text(const Structure& st) {
    std::string out;
    out.reserve(st.atoms.size() * 82 + 64);
    char buf[128];
    Index chain = kInvalid;
    int serial = 0;
    for (const Atom& a : st.atoms) {
        const std::string& cname = st.chains.at(a.chain);
        if (cname.size() > 1)
            fail<InvalidArgument>(st.source, ": chain name '", cname,
                                  "' is longer than one character; pdb2pqr needs PDB format "
                                  "(select chains with ApbsOptions::structure.chains)");
        if (chain != kInvalid && a.chain != chain) out += "TER\n";
        chain = a.chain;
        for (int d = 0; d < 3; ++d)
            if (!(a.position[d] > -999.9 && a.position[d] < 9999.9))
                fail<InvalidArgument>(st.source, ": atom ", a.serial, " coordinate ", a.position[d],
                                      " does not fit the PDB format");
        if (a.residue_number < -999 || a.residue_number > 9999)
            fail<InvalidArgument>(st.source, ": residue number ", a.residue_number,
                                  " does not fit the PDB format");
        std::string name = a.atom_name.substr(0, 4);
        if (name.size() < 4 && a.element.size() < 2) name = " " + name;
        const std::string res = a.residue_name.substr(0, 3);
        const std::string el = a.element.substr(0, 2);
        serial = serial % 99999 + 1;
        std::snprintf(
            buf, sizeof buf, "%-6s%5d %-4s %3s %c%4d%c   %8.3f%8.3f%8.3f%6.2f%6.2f          %2s\n",
            a.hetatm ? "HETATM" : "ATOM", serial, name.c_str(), res.c_str(),
            cname.empty() ? ' ' : cname[0], static_cast<int>(a.residue_number), a.insertion_code,
            a.position.x(), a.position.y(), a.position.z(), 1.0, 0.0, el.c_str());
        out += buf;
    }
    out += "TER\nEND\n";
    return out;
}

/// Whitespace-separated PQR records (APBS's reader): no chain column.
std::string pqr_text(const Structure& st) {
    std::string out;
    out.reserve(st.atoms.size() * 80);
    char buf[256];
    int serial = 0;
    for (const Atom& a : st.atoms) {
        if (!std::isfinite(a.charge))
            fail<InvalidArgument>(st.source, ": atom ", a.serial, " has no charge");
        const auto word = [](const std::string& s) {
            std::string w = s.empty() ? std::string("X") : s.substr(0, 8);
            std::replace_if(
                w.begin(), w.end(), [](char c) { return c == ' ' || c == '\t'; }, '_');
            return w;
        };
        ++serial;
        std::snprintf(buf, sizeof buf, "%s %d %s %s %d %.4f %.4f %.4f %.6f %.4f\n",
                      a.hetatm ? "HETATM" : "ATOM", serial, word(a.atom_name).c_str(),
                      word(a.residue_name).c_str(), static_cast<int>(a.residue_number),
                      a.position.x(), a.position.y(), a.position.z(), a.charge, a.radius);
        out += buf;
    }
    return out;
}

std::string fixed(double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.4f", v);
    return buf;
}

std::string triple(const Vec3& v) {
    return fixed(v.x()) + " " + fixed(v.y()) + " " + fixed(v.z());
}

double physical_memory() {
    const long pages = ::sysconf(_SC_PHYS_PAGES), size = ::sysconf(_SC_PAGESIZE);
    if (pages <= 0 || size <= 0) return 8e9;
    return static_cast<double>(pages) * static_cast<double>(size);
}

/// APBS mg-auto memory: about 500 bytes per grid point (measured with APBS 3.4.1).
constexpr double kApbsBytesPerPoint = 500.0;

}  // namespace

// ---- Grid and input -----------------------------------------------------------------

Vec3 ApbsGrid::fine_spacing() const {
    return {fine_length.x() / (dime[0] - 1), fine_length.y() / (dime[1] - 1),
            fine_length.z() / (dime[2] - 1)};
}

ApbsGrid apbs_grid(const Vec3& lo, const Vec3& hi, const ApbsOptions& o) {
    check_options(o);
    for (int d = 0; d < 3; ++d)
        if (!(std::isfinite(lo[d]) && std::isfinite(hi[d]) && hi[d] >= lo[d] &&
              hi[d] - lo[d] < 1e5))
            fail<InvalidArgument>("apbs_grid: bad box [", lo[d], ", ", hi[d], "] along ", "xyz"[d]);
    ApbsGrid g;
    g.center = 0.5 * (lo + hi);
    for (int d = 0; d < 3; ++d) {
        const double L = hi[d] - lo[d];
        g.fine_length[d] = L + 2.0 * o.fine_margin;
        g.coarse_length[d] = std::max(o.coarse_factor * L, g.fine_length[d] + 20.0);
        const double intervals = std::ceil(g.fine_length[d] / o.grid_spacing - 1e-9);
        const double blocks = std::max(1.0, std::ceil(intervals / 32.0));
        if (blocks > 1000)
            fail<InvalidArgument>("apbs_grid: ", g.fine_length[d], " Angstrom at spacing ",
                                  o.grid_spacing, " needs more than 32001 grid points");
        g.dime[d] = 32 * static_cast<int>(blocks) + 1;
    }
    const double limit = o.max_memory_bytes > 0.0 ? o.max_memory_bytes : 0.5 * physical_memory();
    const auto memory = [&] {
        return kApbsBytesPerPoint * g.dime[0] * static_cast<double>(g.dime[1]) * g.dime[2];
    };
    const std::array<int, 3> wanted = g.dime;
    while (memory() > limit) {
        const int d =
            static_cast<int>(std::max_element(g.dime.begin(), g.dime.end()) - g.dime.begin());
        if (g.dime[d] <= 33) break;
        g.dime[d] -= 32;
    }
    if (g.dime != wanted) {
        const Vec3 h = g.fine_spacing();
        log_message(o.log, LogLevel::Warning,
                    detail::concat("apbs: grid reduced from dime ", wanted[0], " ", wanted[1], " ",
                                   wanted[2], " to ", g.dime[0], " ", g.dime[1], " ", g.dime[2],
                                   " to fit about ", limit / 1e9, " GB (fine spacing ", h.x(), ", ",
                                   h.y(), ", ", h.z(), " Angstrom)"));
    }
    return g;
}

std::string apbs_input(const ApbsGrid& g, const std::string& pqr_name, const ApbsOptions& o) {
    check_options(o);
    if (pqr_name.empty() || pqr_name.find_first_of(" \t\n") != std::string::npos)
        fail<InvalidArgument>("apbs_input: bad PQR file name '", pqr_name, "'");
    std::ostringstream s;
    s << "# APBS input written by molmra\n"
      << "read\n"
      << "    mol pqr " << pqr_name << "\n"
      << "end\n"
      << "elec name molmra\n"
      << "    mg-auto\n"
      << "    dime " << g.dime[0] << " " << g.dime[1] << " " << g.dime[2] << "\n"
      << "    cglen " << triple(g.coarse_length) << "\n"
      << "    fglen " << triple(g.fine_length) << "\n"
      << "    cgcent " << triple(g.center) << "\n"
      << "    fgcent " << triple(g.center) << "\n"
      << "    mol 1\n"
      << "    " << (o.nonlinear ? "npbe" : "lpbe") << "\n"
      << "    bcfl sdh\n";
    if (o.ionic_strength > 0.0) {
        s << "    ion charge 1 conc " << fixed(o.ionic_strength) << " radius 2.0\n"
          << "    ion charge -1 conc " << fixed(o.ionic_strength) << " radius 2.0\n";
    }
    s << "    pdie " << fixed(o.solute_dielectric) << "\n"
      << "    sdie " << fixed(o.solvent_dielectric) << "\n"
      << "    srfm smol\n"
      << "    chgm spl2\n"
      << "    sdens 10.0\n"
      << "    srad " << fixed(o.solvent_radius) << "\n"
      << "    swin 0.3\n"
      << "    temp " << fixed(o.temperature) << "\n"
      << "    calcenergy no\n"
      << "    calcforce no\n"
      << "    write pot dx pot\n"
      << "end\n"
      << "quit\n";
    return s.str();
}

// ---- The pipeline -------------------------------------------------------------------

std::vector<double> apbs_potential(const Mesh& mesh, const std::string& structure_path,
                                   const ApbsOptions& o, ApbsReport* report_out) {
    const Clock::time_point t0 = Clock::now();
    check_options(o);
    const Index nv = mesh.num_vertices();
    if (nv == 0) fail<InvalidArgument>("apbs: the mesh has no vertices");
    const std::vector<Vec3> normal = checked_vertex_normals(mesh, o.sample_offset != 0.0);
    Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    for (Index v = 0; v < nv; ++v) {
        const Vec3 p = mesh.position(v);
        const Vec3 q = normal.empty() ? p : Vec3(p + o.sample_offset * normal[v]);
        lo = lo.cwiseMin(p).cwiseMin(q);
        hi = hi.cwiseMax(p).cwiseMax(q);
    }
    ApbsReport report;

    // 1. The structure.
    stage(o, 0.0, "structure");
    const bool pqr_input = structure_format_from_path(structure_path) == StructureFormat::Pqr;
    ReadStructureOptions ro = o.structure;
    if (!ro.log) ro.log = o.log;
    if (pqr_input) {
        ro.hydrogens = true;
        ro.pqr_radii = true;
    }
    const Structure st = read_structure(structure_path, ro);
    log_message(o.log, LogLevel::Info,
                detail::concat("apbs: ", structure_path, ": ", st.summary.line()));
    stage(o, 1.0, "structure");

    TempDir dir(o.work_dir, o.keep_files);
    report.work_dir = dir.path();
    if (o.keep_files)
        log_message(o.log, LogLevel::Info, detail::concat("apbs: files kept in ", dir.path()));

    // 2. Charges and radii.
    const std::string pqr = dir.file("mol.pqr");
    if (pqr_input) {
        write_file_atomic(pqr, pqr_text(st));
    } else {
        stage(o, 0.0, "pdb2pqr");
        write_file_atomic(dir.file("in.pdb"), pdb_text(st));
        std::vector<std::string> argv = {o.pdb2pqr, "--ff=" + o.force_field, "--keep-chain"};
        argv.insert(argv.end(), o.pdb2pqr_args.begin(), o.pdb2pqr_args.end());
        argv.push_back("in.pdb");
        argv.push_back("mol.pqr");
        report.seconds_pdb2pqr =
            run_tool("pdb2pqr", "pdb2pqr", "pdb2pqr", argv, dir, "pdb2pqr", o, report);
        std::error_code ec;
        if (!std::filesystem::exists(pqr, ec))
            fail<Error>("pdb2pqr: ", command_line(argv), " wrote no PQR file",
                        output_tail(dir.file("pdb2pqr.out"), dir.file("pdb2pqr.err")));
        stage(o, 1.0, "pdb2pqr");
    }
    Structure charged;
    try {
        ReadStructureOptions all;
        all.hydrogens = all.waters = all.hetatm = true;
        charged = read_structure(pqr, all);
    } catch (const Error& e) {
        if (pqr_input) throw;
        fail<Error>("pdb2pqr: its output is unusable: ", e.what(),
                    output_tail(dir.file("pdb2pqr.out"), dir.file("pdb2pqr.err")));
    }
    report.atoms = charged.atoms.size();
    for (const Atom& a : charged.atoms) {
        report.net_charge += a.charge;
        lo = lo.cwiseMin(a.position - Vec3::Constant(a.radius));
        hi = hi.cwiseMax(a.position + Vec3::Constant(a.radius));
    }
    log_message(o.log, LogLevel::Info,
                detail::concat("apbs: ", report.atoms, " atoms, net charge ",
                               std::round(report.net_charge * 1000.0) / 1000.0, " e"));

    // 3. APBS.
    stage(o, 0.0, "apbs");
    report.grid = apbs_grid(lo, hi, o);
    report.input = apbs_input(report.grid, "mol.pqr", o);
    write_file_atomic(dir.file("apbs.in"), report.input);
    {
        const Vec3 h = report.grid.fine_spacing();
        log_message(o.log, LogLevel::Info,
                    detail::concat("apbs: dime ", report.grid.dime[0], " ", report.grid.dime[1],
                                   " ", report.grid.dime[2], ", fine spacing ", h.x(), " ", h.y(),
                                   " ", h.z(), " Angstrom"));
    }
    const std::vector<std::string> argv = {o.apbs, "apbs.in"};
    report.seconds_apbs = run_tool("apbs", "apbs", "apbs", argv, dir, "apbs", o, report);
    std::string dx = dir.file("pot.dx");
    std::error_code ec;
    if (!std::filesystem::exists(dx, ec)) dx = dir.file("pot-PE0.dx");  // APBS 3.x naming
    if (!std::filesystem::exists(dx, ec))
        fail<Error>("apbs: ", command_line(argv), " wrote no potential map (pot.dx)",
                    output_tail(dir.file("apbs.out"), dir.file("apbs.err")));
    stage(o, 1.0, "apbs");

    // 4. Sampling.
    stage(o, 0.0, "sample");
    ReadMapOptions mo;
    mo.format = MapFormat::Dx;
    mo.unit = "kT/e";
    mo.log = o.log;
    const VolumeMap map = read_volume_map(dx, mo);
    SampleOptions so;
    so.outside = OutsidePolicy::Error;
    so.threads = o.threads;
    so.log = o.log;
    const Mesh points =
        sample_points(mesh, normal, o.sample_offset, charged.atoms, report.offset_reduced);
    if (report.offset_reduced > 0)
        log_message(o.log, LogLevel::Info,
                    detail::concat("apbs: ", report.offset_reduced, " of ", nv,
                                   " sample points are closer than sample_offset to the surface "
                                   "(the full offset ends inside an atom)"));
    std::vector<double> phi = sample_map(map, points, so);
    stage(o, 1.0, "sample");

    const auto [mn, mx] = std::minmax_element(phi.begin(), phi.end());
    report.min = *mn;
    report.max = *mx;
    report.seconds_total = seconds_since(t0);
    log_message(o.log, LogLevel::Info,
                detail::concat("apbs: potential at ", nv, " vertices in [", report.min, ", ",
                               report.max, "] kT/e (", report.seconds_total, " s)"));
    if (report_out) *report_out = std::move(report);
    return phi;
}

void add_apbs_potential_attribute(Mesh& mesh, const std::string& structure_path,
                                  const ApbsOptions& options, ApbsReport* report) {
    std::vector<double> phi = apbs_potential(mesh, structure_path, options, report);
    if (mesh.has_attribute("potential_apbs")) mesh.remove_attribute("potential_apbs");
    Attribute& a = mesh.add_attribute("potential_apbs", 1, ScalarType::Float64);
    a.data = std::move(phi);
}

}  // namespace molmra

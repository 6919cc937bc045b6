// Micro benchmarks of the multiresolution engine (Google Benchmark).
// Whole-command comparisons with the peer (OpenMesh) are in benchmarks/run.sh.
#include <benchmark/benchmark.h>
#include <malloc.h>

#include <map>
#include <molmra/decompose.hpp>
#include <molmra/reconstruct.hpp>
#include <molmra/shapes.hpp>

using namespace molmra;

namespace {

const Mesh& blob(int s) {
    static std::map<int, Mesh> cache;
    auto it = cache.find(s);
    if (it == cache.end()) it = cache.emplace(s, make_blob(s, 1)).first;
    return it->second;
}

const Hierarchy& hierarchy(int s) {
    static std::map<int, Hierarchy> cache;
    auto it = cache.find(s);
    if (it == cache.end()) it = cache.emplace(s, decompose(blob(s), {})).first;
    return it->second;
}

void BM_Decompose(benchmark::State& state) {
    const Mesh& m = blob(static_cast<int>(state.range(0)));
    DecomposeOptions o;
    o.threads = static_cast<int>(state.range(1));
    for (auto _ : state) benchmark::DoNotOptimize(decompose(m, o));
    state.counters["vertices"] = m.num_vertices();
    state.counters["vertices/s"] =
        benchmark::Counter(m.num_vertices(), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_DecomposeCost(benchmark::State& state) {
    const Mesh& m = blob(8);
    DecomposeOptions o;
    o.threads = 1;
    o.cost = static_cast<CollapseCost>(state.range(0));
    state.SetLabel(std::string(to_string(o.cost)));
    for (auto _ : state) benchmark::DoNotOptimize(decompose(m, o));
    state.counters["vertices/s"] =
        benchmark::Counter(m.num_vertices(), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_Reconstruct(benchmark::State& state) {
    const Hierarchy& h = hierarchy(static_cast<int>(state.range(0)));
    ReconstructOptions o;
    o.threads = static_cast<int>(state.range(1));
    double updates = 0;
    for (int k = 0; k < h.num_levels(); ++k) updates += h.level_vertices(k);
    for (auto _ : state) benchmark::DoNotOptimize(reconstruct(h, o));
    state.counters["vertex_updates/s"] =
        benchmark::Counter(updates, benchmark::Counter::kIsIterationInvariantRate);
    state.counters["bytes/vertex"] = static_cast<double>(h.memory_bytes()) / h.num_vertices;
}

}  // namespace

BENCHMARK(BM_Decompose)
    ->Args({6, 1})
    ->Args({8, 1})
    ->Args({8, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_DecomposeCost)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Reconstruct)
    ->Args({6, 1})
    ->Args({8, 1})
    ->Args({8, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
int main(int argc, char** argv) {
    // Large blocks from the heap, so that memory freed by one iteration is reused by the next
    // without new page faults (as the molmra tool does, apps/main.cpp).
    mallopt(M_MMAP_THRESHOLD, 256 << 20);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
    benchmark::Initialize(&argc, argv);
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}

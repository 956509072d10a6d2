// Speed of the whole calibration on a 1-hour recording (1 kHz IMU, 200 Hz optical), with
// parsing measured separately. Run: build/bench/imualign_bench (see README).
#include <benchmark/benchmark.h>

#include <sys/resource.h>

#include <filesystem>

#include "imualign/calibrate.h"
#include "imualign/streaming.h"
#include "gyro_integration.h"
#include "io/csv.h"
#include "simulate.h"
#include "triad.h"

namespace {

using namespace imualign;

const SimulatedRecording& hour() {
  static const SimulatedRecording rec = [] {
    SimulationOptions s;
    s.seed = 42;
    s.duration_s = 3600.0;
    s.imu_rate_hz = 1000.0;
    s.optical_rate_hz = 200.0;
    return simulate(s);
  }();
  return rec;
}

const OrientationSeries& hour_orientation() {
  static const OrientationSeries o = cluster_orientation(hour().markers, {}).orientation;
  return o;
}

struct Files {
  std::string imu, markers;
  Files() {
    const auto dir = std::filesystem::temp_directory_path() / "imualign_bench";
    std::filesystem::create_directories(dir);
    imu = (dir / "imu.csv").string();
    markers = (dir / "optical.csv").string();
    write_imu_csv(imu, hour().imu);
    write_markers_csv(markers, hour().markers);
  }
};
const Files& files() {
  static const Files f;
  return f;
}

// The 1-hour recording and its files are made once, before any timed loop.
void warm_up() {
  hour();
  hour_orientation();
}

double peak_memory_mb();

void set_counters(benchmark::State& state) {
  state.counters["peak_MB"] = peak_memory_mb();
  state.counters["imu_samples"] = static_cast<double>(hour().imu.size());
  state.counters["optical_samples"] = static_cast<double>(hour().markers.frames());
}

// The main figure: everything after parsing (cluster fit + rates + integration + GN + covariance).
void BM_CalibrateFromMarkers_1h(benchmark::State& state) {
  warm_up();
  for (auto _ : state) {
    const ClusterResult c = cluster_orientation(hour().markers, {});
    CalibrationResult r = calibrate(hour().imu, c.orientation, {});
    benchmark::DoNotOptimize(r);
  }
  set_counters(state);
}
BENCHMARK(BM_CalibrateFromMarkers_1h)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// Argument: CalibrationOptions::threads (1: one thread; 2: the passes over the windows on two,
// src/pipeline.h; the same result to the last bit).
void BM_CalibrateFromOrientation_1h(benchmark::State& state) {
  CalibrationOptions o;
  o.threads = static_cast<unsigned>(state.range(0));
  warm_up();
  for (auto _ : state) {
    CalibrationResult r = calibrate(hour().imu, hour_orientation(), o);
    benchmark::DoNotOptimize(r);
  }
  set_counters(state);
}
BENCHMARK(BM_CalibrateFromOrientation_1h)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// The offset given (--time-offset-s): no search, no clock parameters.
void BM_CalibrateFixedOffset_1h(benchmark::State& state) {
  CalibrationOptions o;
  o.estimate_time_offset = false;
  warm_up();
  for (auto _ : state) {
    CalibrationResult r = calibrate(hour().imu, hour_orientation(), o);
    benchmark::DoNotOptimize(r);
  }
  set_counters(state);
}
BENCHMARK(BM_CalibrateFixedOffset_1h)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_CalibratePaper_1h(benchmark::State& state) {
  CalibrationOptions o;
  o.method = Method::paper;
  ClusterOptions triad;
  triad.fit = ClusterFit::triad;
  warm_up();
  for (auto _ : state) {
    const ClusterResult c = cluster_orientation(hour().markers, triad);
    CalibrationResult r = calibrate(hour().imu, c.orientation, o);
    benchmark::DoNotOptimize(r);
  }
  set_counters(state);
}
BENCHMARK(BM_CalibratePaper_1h)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_ClusterOrientation_1h(benchmark::State& state) {
  warm_up();
  for (auto _ : state) {
    ClusterResult c = cluster_orientation(hour().markers, {});
    benchmark::DoNotOptimize(c);
  }
}
BENCHMARK(BM_ClusterOrientation_1h)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_IntegrateGyro_1h(benchmark::State& state) {
  std::vector<double> bp = hour().markers.time_s;
  warm_up();
  for (auto _ : state) {
    GyroPrefix p = integrate_gyro(hour().imu, bp, Vector3d::Zero());
    benchmark::DoNotOptimize(p);
  }
}
BENCHMARK(BM_IntegrateGyro_1h)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// Peak resident memory of the process so far (MB), as a counter of each benchmark.
double peak_memory_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;
}

// The live estimate (streaming.h): adding one second of both streams (1000 gyro samples, 200
// optical frames), and asking for the estimate, which must take microseconds whatever was added.
const SimulatedRecording& minute() {
  static const SimulatedRecording rec = [] {
    SimulationOptions s;
    s.seed = 43;
    s.duration_s = 60.0;
    return simulate(s);
  }();
  return rec;
}

StreamingCalibrator streamed(const SimulatedRecording& rec, std::size_t gyro, std::size_t frames) {
  StreamingOptions o;
  o.time_offset_s = rec.truth.time_offset_s;
  StreamingCalibrator c(o);
  std::size_t i = 0, k = 0;
  while (i < gyro || k < frames) {
    if (k >= frames || (i < gyro && rec.imu.time_s[i] + o.time_offset_s <= rec.orientation.time_s[k])) {
      c.add_gyro(rec.imu.time_s[i], rec.imu.gyro_imu_rad_s[i]);
      ++i;
    } else {
      c.add_orientation(rec.orientation.time_s[k], rec.orientation.q_world_marker[k]);
      ++k;
    }
  }
  return c;
}

void BM_StreamingAddOneMinute(benchmark::State& state) {
  const SimulatedRecording& rec = minute();
  for (auto _ : state) {
    StreamingCalibrator c = streamed(rec, rec.imu.size(), rec.orientation.size());
    benchmark::DoNotOptimize(c);
  }
  state.counters["samples"] = static_cast<double>(rec.imu.size() + rec.orientation.size());
}
BENCHMARK(BM_StreamingAddOneMinute)->Unit(benchmark::kMillisecond);

void BM_StreamingEstimate(benchmark::State& state) {
  const SimulatedRecording& rec = minute();
  const StreamingCalibrator c = streamed(rec, rec.imu.size(), rec.orientation.size());
  for (auto _ : state) benchmark::DoNotOptimize(c.estimate());
}
BENCHMARK(BM_StreamingEstimate)->Unit(benchmark::kMicrosecond);

// Parsing alone; the argument is the number of threads (ReadOptions::threads).
void BM_ParseImuCsv_1h(benchmark::State& state) {
  const std::string path = files().imu;
  ReadOptions options;
  options.threads = static_cast<unsigned>(state.range(0));
  for (auto _ : state) {
    ImuSeries imu = read_imu_csv(path, options);
    benchmark::DoNotOptimize(imu);
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) *
                          static_cast<int64_t>(std::filesystem::file_size(path)));
  state.counters["peak_MB"] = peak_memory_mb();
}
BENCHMARK(BM_ParseImuCsv_1h)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_ParseMarkerCsv_1h(benchmark::State& state) {
  const std::string path = files().markers;
  ReadOptions options;
  options.threads = static_cast<unsigned>(state.range(0));
  for (auto _ : state) {
    OpticalRecording rec = read_optical_csv(path, options);
    benchmark::DoNotOptimize(rec);
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) *
                          static_cast<int64_t>(std::filesystem::file_size(path)));
  state.counters["peak_MB"] = peak_memory_mb();
}
BENCHMARK(BM_ParseMarkerCsv_1h)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();

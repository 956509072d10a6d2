// The two-thread pipeline (src/pipeline.h): every item once, in order, errors from either side
// rethrown without a hang; and a calibration gives the same bits on one thread as on two.
#include "pipeline.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cstring>
#include <new>
#include <stdexcept>
#include <vector>

#include "imualign/calibrate.h"
#include "simulate.h"

namespace imualign {
namespace {

struct Item {
  int k = 0;
  double payload[5] = {};
};

std::vector<int> run(bool parallel, int n) {
  std::vector<int> seen;
  run_pipeline<Item>(
      parallel,
      [&](auto&& emit) {
        Item it;
        for (int k = 0; k < n; ++k) {
          it.k = k;
          it.payload[4] = 2.0 * k;
          emit(it);
        }
      },
      [&](const Item& it) {
        EXPECT_EQ(it.payload[4], 2.0 * it.k);
        seen.push_back(it.k);
      });
  return seen;
}

TEST(Pipeline, HandsOnEveryItemOnceInOrder) {
  // Around the block size (256) and the ring (8 blocks), and far beyond it.
  for (int n : {0, 1, 255, 256, 257, 2048, 2049, 100000}) {
    for (bool parallel : {false, true}) {
      const std::vector<int> seen = run(parallel, n);
      ASSERT_EQ(seen.size(), static_cast<std::size_t>(n)) << "n " << n << " parallel " << parallel;
      for (int k = 0; k < n; ++k) ASSERT_EQ(seen[static_cast<std::size_t>(k)], k);
    }
  }
}

TEST(Pipeline, AProducersErrorReachesTheCaller) {
  EXPECT_THROW(run_pipeline<Item>(
                   true,
                   [&](auto&& emit) {
                     for (int k = 0; k < 5000; ++k) {
                       if (k == 3000) throw std::runtime_error("producer");
                       emit(Item{k, {}});
                     }
                   },
                   [&](const Item&) {}),
               std::runtime_error);
}

TEST(Pipeline, AConsumersErrorStopsTheProducer) {
  // The producer would fill the ring and wait for room for ever if the failure did not stop it.
  int consumed = 0;
  try {
    run_pipeline<Item>(
        true,
        [&](auto&& emit) {
          for (int k = 0; k < 1000000; ++k) emit(Item{k, {}});
        },
        [&](const Item& it) {
          ++consumed;
          if (it.k == 10) throw std::logic_error("consumer");
        });
    FAIL() << "no exception";
  } catch (const std::logic_error& e) {
    EXPECT_STREQ(e.what(), "consumer");
  }
  EXPECT_EQ(consumed, 11);
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// run_on_threads: every piece runs, and one that throws (an allocation that fails) reaches the
// caller after the others have finished, never std::terminate.
TEST(Pipeline, ACoarsePiecesErrorReachesTheCallerAfterAllHaveRun) {
  std::vector<std::atomic<int>> ran(4);
  auto work = [&](std::size_t i) {
    ran[i] = 1;
    if (i == 2) throw std::bad_alloc();
    if (i == 3) throw std::runtime_error("piece 3");
  };
  EXPECT_THROW(run_on_threads(4, work), std::bad_alloc);  // the lowest piece's
  for (const auto& r : ran) EXPECT_EQ(r.load(), 1);
  std::atomic<int> count{0};
  run_on_threads(3, [&](std::size_t) { ++count; });
  EXPECT_EQ(count.load(), 3);
}

TEST(Pipeline, ACalibrationIsTheSameToTheLastBitOnOneThreadAndOnTwo) {
  SimulationOptions sim;
  sim.seed = 21;
  sim.duration_s = 60.0;  // 12000 windows at 200 Hz: the passes run on two threads
  sim.time_offset_s = 0.2;
  sim.clock_drift_ppm = 20.0;
  const SimulatedRecording rec = simulate(sim);
  CalibrationOptions one, two;
  one.threads = 1;
  two.threads = 2;
  const CalibrationResult a = calibrate_markers(rec.imu, rec.markers, one);
  const CalibrationResult b = calibrate_markers(rec.imu, rec.markers, two);
  ASSERT_TRUE(a.usable) << a.message;
  ASSERT_EQ(a.status, b.status);
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(same_bits(a.q_marker_imu.coeffs()[i], b.q_marker_imu.coeffs()[i])) << i;
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(same_bits(a.gyro_bias_rad_s[i], b.gyro_bias_rad_s[i])) << i;
    EXPECT_TRUE(same_bits(a.rotation_std_deg[i], b.rotation_std_deg[i])) << i;
  }
  EXPECT_TRUE(same_bits(a.time_offset_s, b.time_offset_s));
  EXPECT_TRUE(same_bits(a.clock_drift_ppm, b.clock_drift_ppm));
  for (int i = 0; i < a.covariance.size(); ++i) EXPECT_TRUE(same_bits(a.covariance.data()[i], b.covariance.data()[i])) << i;
}

}  // namespace
}  // namespace imualign

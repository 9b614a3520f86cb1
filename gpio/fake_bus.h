// The fake GPIO bus: a "junction box" directory in which the master's output line and every node's
// input line meet, across processes, the way a trigger cable joins real GPIO pins.
//
//   BUS/.camrig-bus          marker written by CreateFakeBus (RemoveFakeBus refuses a directory without it)
//   BUS/LINE.state           "level=L rising=R falling=F": the physical level and edge counts, under flock
//   BUS/LINE.driver          flock-held by the one OutputLine driving LINE (a pin has one driver)
//   BUS/LINE.d/PID-N.sock    one unix datagram socket per subscribed EdgeSource
//
// Driving a line takes the state lock, changes the level, stamps CLOCK_MONOTONIC, and sends one datagram
// per subscriber with MSG_DONTWAIT. A subscriber whose queue is full (net.unix.max_dgram_qlen, 10 by
// default, like the kernel's small per-line event FIFO) misses that edge and sees a sequence gap; a
// socket nobody holds any more (its process died) is removed on ECONNREFUSED.
//
// Sequence numbers behave like libgpiod 2.x's line_seqno: they count the edges a subscriber's edge
// selection reports (rising-only sources see 1, 2, 3 for successive rising edges), the same numbers in
// every process. active_low inverts the level and swaps rising and falling, as on real hardware.
//
// An EdgeSource's socket belongs to the process that opened it: open sources after fork(), not before.
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "common/status.h"
#include "gpio/gpio.h"

namespace camrig {

// Creates the bus directory (and its parents) with its marker, mode 01777 so that a master and nodes
// running as different users can meet there. Idempotent.
Status CreateFakeBus(const std::string& bus_path);
// Removes a bus created by CreateFakeBus and everything in it. A missing bus is not an error.
Status RemoveFakeBus(const std::string& bus_path);

// Line names become file names in the bus: [A-Za-z0-9_.-], 1-64 characters, not starting with '.'.
Status ValidateFakeLineName(const std::string& line);

// config.backend is ignored; bus_path, line, edge, active_low are used. A missing bus directory is
// Errc::kUnavailable naming the path.
Expected<std::unique_ptr<EdgeSource>> OpenFakeEdgeSource(const LineConfig& config);
// Opening drives the line inactive (as a real output request with initial value 0 does). A second
// driver of the same line is Errc::kUnavailable.
Expected<std::unique_ptr<OutputLine>> OpenFakeOutputLine(const LineConfig& config);

// Live subscribers of a line (the master waits for its nodes with this). Dead sockets are removed.
Expected<std::size_t> CountFakeBusSubscribers(const std::string& bus_path, const std::string& line);

}  // namespace camrig

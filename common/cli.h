// CLI11 for every binary. GCC 12 reports a false -Wnull-dereference inside CLI11's inlined string code;
// it is silenced here, once, rather than in each file that parses flags.
#pragma once

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
#include <CLI/CLI.hpp>
#pragma GCC diagnostic pop

// OMPL's PRM and PRM* on a ROS map (Nav2's depot by default) with the disc
// `cargo bench --bench plan` uses: radius 0.27 m (robot 0.22 + clearance 0.05),
// start (1.5, 1.5), goal (28, 13.5). The figure to set beside the planner's
// "build + query" and "plan()" rows (docs/BENCHMARKS.md).
//
// What is timed, per run: a fresh PRM grown to N milestones (growRoadmap until
// milestoneCount() >= N), then solve() with start and goal (PRM connects them
// to their neighbours and searches the roadmap with A*; its solve() also keeps
// growing the roadmap in a second thread until start and goal connect, and
// polls for that every millisecond). The roadmap growth alone is printed too.
// What is not timed: loading
// the map and the validity grid below (map preprocessing, as the planner's
// collider is outside its own build + query row).
//
// Validity: a state is valid when its cell is free for the disc — every
// blocked cell square (unknown counted blocked, the map edge too) farther
// than the radius from the cell centre — an O(1) look-up into a grid made
// once. Motions are checked by OMPL's discrete motion validator every
// `--step` metres (default one cell, 0.05 m, so no one-cell wall is stepped
// over). This is a fast configuration for OMPL (a look-up, not an exact disc
// test), so a planner faster than it is faster than OMPL's PRM with any
// exact checker.
//
// Build and run (Debian: apt-get install libompl-dev):
//   g++ -O2 -std=c++17 benches/ompl/prm_depot.cpp $(pkg-config --cflags --libs ompl) -o /tmp/ompl_prm
//   /tmp/ompl_prm ../shared/maps/nav2/depot.pgm 0.05 --rounds 20
// Prints one line per (planner, N): median, fastest and slowest wall time, ms.

#include <ompl/base/SpaceInformation.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/planners/prm/PRM.h>
#include <ompl/geometric/planners/prm/PRMstar.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

namespace ob = ompl::base;
namespace og = ompl::geometric;

struct Grid {
    int w = 0, h = 0;
    double res = 0.05;
    std::vector<unsigned char> blocked;  // row 0 = world y bottom
    std::vector<unsigned char> valid;    // cell centre free for the disc
};

static Grid load_pgm(const std::string &path, double res) {
    std::ifstream f(path, std::ios::binary);
    if (!f) {
        std::cerr << "cannot open " << path << "\n";
        std::exit(2);
    }
    std::string magic;
    f >> magic;
    auto next_int = [&]() {
        int v;
        while (f >> std::ws && f.peek() == '#') {
            std::string line;
            std::getline(f, line);
        }
        f >> v;
        return v;
    };
    if (magic != "P5") {
        std::cerr << path << ": not a binary PGM (P5)\n";
        std::exit(2);
    }
    Grid g;
    g.w = next_int();
    g.h = next_int();
    int maxv = next_int();
    f.get();
    std::vector<unsigned char> px(size_t(g.w) * g.h);
    f.read(reinterpret_cast<char *>(px.data()), px.size());
    g.res = res;
    g.blocked.assign(px.size(), 1);
    for (int r = 0; r < g.h; ++r) {
        for (int c = 0; c < g.w; ++c) {
            // map_server trinary, negate 0: p = (max − v) / max; free below 0.25,
            // occupied above 0.65, unknown between (blocked here, as in slipwatch).
            double p = double(maxv - px[size_t(r) * g.w + c]) / maxv;
            int y = g.h - 1 - r;
            g.blocked[size_t(y) * g.w + c] = p < 0.25 ? 0 : 1;
        }
    }
    return g;
}

static void inflate(Grid &g, double radius) {
    int reach = int(std::ceil(radius / g.res)) + 1;
    g.valid.assign(g.blocked.size(), 0);
    for (int y = 0; y < g.h; ++y) {
        for (int x = 0; x < g.w; ++x) {
            double cx = (x + 0.5) * g.res, cy = (y + 0.5) * g.res;
            bool ok = cx >= radius && cy >= radius && cx <= g.w * g.res - radius &&
                      cy <= g.h * g.res - radius;
            for (int j = std::max(0, y - reach); ok && j <= std::min(g.h - 1, y + reach); ++j) {
                for (int i = std::max(0, x - reach); ok && i <= std::min(g.w - 1, x + reach); ++i) {
                    if (!g.blocked[size_t(j) * g.w + i]) continue;
                    double dx = std::max({i * g.res - cx, 0.0, cx - (i + 1) * g.res});
                    double dy = std::max({j * g.res - cy, 0.0, cy - (j + 1) * g.res});
                    if (dx * dx + dy * dy <= radius * radius) ok = false;
                }
            }
            g.valid[size_t(y) * g.w + x] = ok;
        }
    }
}

static double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int main(int argc, char **argv) {
    if (argc < 3) {
        std::cerr << "usage: prm_depot MAP.pgm RESOLUTION [--rounds N] [--step M] [--sizes A,B]\n";
        return 2;
    }
    std::string path = argv[1];
    double res = std::atof(argv[2]);
    int rounds = 20;
    double step = res;
    std::vector<unsigned> sizes = {500, 4000};
    for (int i = 3; i + 1 < argc; i += 2) {
        std::string k = argv[i];
        if (k == "--rounds") rounds = std::atoi(argv[i + 1]);
        else if (k == "--step") step = std::atof(argv[i + 1]);
        else if (k == "--sizes") {
            sizes.clear();
            std::stringstream ss(argv[i + 1]);
            std::string t;
            while (std::getline(ss, t, ',')) sizes.push_back(unsigned(std::atoi(t.c_str())));
        }
    }
    const double radius = 0.27;
    const double start[2] = {1.5, 1.5}, goal[2] = {28.0, 13.5};
    Grid g = load_pgm(path, res);
    inflate(g, radius);
    ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
    ompl::RNG::setSeed(42);

    auto space = std::make_shared<ob::RealVectorStateSpace>(2);
    ob::RealVectorBounds b(2);
    b.setLow(0, 0.0);
    b.setHigh(0, g.w * g.res);
    b.setLow(1, 0.0);
    b.setHigh(1, g.h * g.res);
    space->setBounds(b);
    auto si = std::make_shared<ob::SpaceInformation>(space);
    const Grid *gp = &g;
    si->setStateValidityChecker([gp](const ob::State *s) {
        const double *v = s->as<ob::RealVectorStateSpace::StateType>()->values;
        int x = int(v[0] / gp->res), y = int(v[1] / gp->res);
        if (x < 0 || y < 0 || x >= gp->w || y >= gp->h) return false;
        return gp->valid[size_t(y) * gp->w + x] != 0;
    });
    si->setStateValidityCheckingResolution(step / space->getMaximumExtent());
    si->setup();

    std::printf("map %s: %d x %d cells, %.3f m; disc %.2f m; motion check every %.3f m\n",
                path.c_str(), g.w, g.h, g.res, radius, step);
    for (bool star : {false, true}) {
        for (unsigned n : sizes) {
            std::vector<double> ms, grow_ms;
            int solved = 0;
            double len = 0.0;
            for (int r = 0; r < rounds; ++r) {
                auto pdef = std::make_shared<ob::ProblemDefinition>(si);
                ob::ScopedState<> s(space), q(space);
                s[0] = start[0];
                s[1] = start[1];
                q[0] = goal[0];
                q[1] = goal[1];
                pdef->setStartAndGoalStates(s, q);
                // Any path satisfies the objective, so PRM* stops at its first
                // solution instead of improving it until the time limit.
                auto obj = std::make_shared<ob::PathLengthOptimizationObjective>(si);
                obj->setCostThreshold(ob::Cost(std::numeric_limits<double>::infinity()));
                pdef->setOptimizationObjective(obj);
                std::shared_ptr<og::PRM> prm;
                if (star) prm = std::make_shared<og::PRMstar>(si);
                else prm = std::make_shared<og::PRM>(si);  // k = 10 by default
                prm->setProblemDefinition(pdef);
                auto t0 = std::chrono::steady_clock::now();
                prm->setup();
                og::PRM *p = prm.get();
                prm->growRoadmap(ob::PlannerTerminationCondition(
                    [p, n] { return p->milestoneCount() >= n; }));
                auto tg = std::chrono::steady_clock::now();
                ob::PlannerStatus st = prm->solve(ob::plannerOrTerminationCondition(
                    ob::exactSolnPlannerTerminationCondition(pdef),
                    ob::timedPlannerTerminationCondition(5.0)));
                auto t1 = std::chrono::steady_clock::now();
                ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
                grow_ms.push_back(std::chrono::duration<double, std::milli>(tg - t0).count());
                if (st == ob::PlannerStatus::EXACT_SOLUTION) {
                    ++solved;
                    len += pdef->getSolutionPath()->length();
                }
            }
            std::printf("%-8s N=%-5u median %8.2f ms  (roadmap %.2f)  fastest %8.2f  slowest %8.2f  solved %d/%d  mean length %.2f m\n",
                        star ? "PRMstar" : "PRM", n, median(ms), median(grow_ms),
                        *std::min_element(ms.begin(), ms.end()),
                        *std::max_element(ms.begin(), ms.end()), solved, rounds,
                        solved ? len / solved : 0.0);
            std::fflush(stdout);
        }
    }
    return 0;
}

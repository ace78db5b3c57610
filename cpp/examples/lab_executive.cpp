// A lab's own executive in C++ driving parsurg's sim over LCM with lcm-gen's C++ headers: debridement
// Case I (paper IV-A: one arm, an FSM) — look, take the piece closest to the tool, drop it above the
// bowl, look again, until no piece is left on the tissue. It is a lockstep peer of `parsurg sim`
// (acks every sim/clock as "lab") and uses the detections of `parsurg perceive --live`.
//
// Build (see README "Driving parsurg from C++"):
//   parsurg lcm cpp-headers --out target/lcm-cpp
//   g++ -std=c++11 -O1 -I target/lcm-cpp cpp/examples/lab_executive.cpp -llcm -o target/lab_executive
// Run (each in its own terminal, the same URL):
//   parsurg sim --scene debridement --seed 1 --url URL --peers lab,perception
//   parsurg perceive --live --url URL --scene debridement --seed 1
//   target/lab_executive URL [SIM_TIMEOUT_S]
// Prints the sim's sim/trial summary; exits 0 if the trial succeeded, 1 if not, 2 on a bus error or
// when the sim is silent for SIM_TIMEOUT_S seconds (default 60, as `parsurg exec --sim-timeout-s`).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>
#include <parsurg/capture_request_t.hpp>
#include <parsurg/cartesian_command_t.hpp>
#include <parsurg/cartesian_state_t.hpp>
#include <parsurg/clock_ack_t.hpp>
#include <parsurg/clock_tick_t.hpp>
#include <parsurg/detection_list_t.hpp>
#include <parsurg/exec_event_t.hpp>
#include <parsurg/joint_command_t.hpp>
#include <parsurg/joint_state_t.hpp>
#include <parsurg/operating_state_t.hpp>
#include <parsurg/trial_summary_t.hpp>

namespace {

// Heights of the tool tip above the tissue, m (models/scenes/debridement.toml [reach]).
const double kGraspHeightM = 0.011;
const double kClearanceHeightM = 0.04;
const double kSurfaceHeightM = 0.0;  // [tissue] surface_height_m
// A piece within this xy distance of the bowl's centre is in it: half the bowl area's radius, the rim
// (12.5 mm, [bowl] top_radius_m) plus 14 mm, as parsurg's own skills count it.
const double kInBowlM = 0.5 * (0.0125 + 0.014);
// A detection this far above the surface is not lying on the tissue (parsurg's skills: 6 mm).
const double kOnSurfaceM = 0.006;
// Jaw goals, rad, and the gap that tells a held piece (parsurg's skills: open 1.0, closed 0, 0.02).
const double kJawOpenRad = 1.0;
const double kJawClosedRad = 0.0;
const double kHoldingRad = 0.02;
// Tool pointing down (world −z), x and y swapped: a half turn about (1, 1, 0)/√2 (parsurg's
// kinematics::tool_down_rotation), as w, x, y, z.
const double kToolDownWxyz[4] = {0.0, std::sqrt(0.5), std::sqrt(0.5), 0.0};
const char* kArm = "PSM1";
const char* kPeer = "lab";
const int kMaxPicks = 40;

struct Point {
    double x, y, z;
};

double xy_distance(const Point& a, const Point& b) { return std::hypot(a.x - b.x, a.y - b.y); }

enum class Step { Look, Open, Above, Down, Close, Up, AboveBowl, Release, Done, Failed };

class LabExecutive {
  public:
    explicit LabExecutive(lcm::LCM* bus) : bus_(bus) {
        bus->subscribe("sim/clock", &LabExecutive::on_clock, this);
        bus->subscribe(std::string(kArm) + "/operating_state", &LabExecutive::on_state, this);
        bus->subscribe(std::string(kArm) + "/measured_cp", &LabExecutive::on_cp, this);
        bus->subscribe(std::string(kArm) + "/jaw/measured_js", &LabExecutive::on_jaw, this);
        bus->subscribe("perception/detections", &LabExecutive::on_detections, this);
        bus->subscribe("sim/trial", &LabExecutive::on_trial, this);
    }

    bool over() const { return trial_over_; }
    // When the sim was last heard (its clock or the trial's end); other programs on the bus do not count.
    std::chrono::steady_clock::time_point last_heard() const { return last_heard_; }
    const parsurg::trial_summary_t& summary() const { return summary_; }

    // Runs the tick whose clock arrived, unless it must wait for the detections of a look.
    void try_step() {
        if (!has_clock_) return;
        const parsurg::clock_tick_t clock = clock_;
        if (clock.tick >= 0 && clock.tick > last_tick_) {
            if (look_utime_ >= 0 && !usable_detections(clock.utime)) {
                // The frame comes the tick after the request; from two periods on, wait for it.
                if (clock.utime >= look_utime_ + 2 * clock.period_us) return;
            }
            last_tick_ = clock.tick;
            step(clock.utime);
        }
        has_clock_ = false;
        parsurg::clock_ack_t ack;
        ack.utime = clock.utime;
        ack.tick = clock.tick;
        ack.peer = kPeer;
        ack.run_id = clock.run_id;
        // This executive does not sleep: it asks for every tick (no wake conditions).
        ack.wake = parsurg::clock_ack_t::WAKE_NEXT_TICK;
        ack.wake_utime = -1;
        ack.num_wake_arms = 0;
        ack.num_wake_channels = 0;
        bus_->publish("sim/ack", &ack);
    }

  private:
    // Follows the run of the first join tick heard; ticks of other runs, or older than the last one
    // run, are ignored (LCM has no authentication: anything on the bus arrives here).
    void on_clock(const lcm::ReceiveBuffer*, const std::string&, const parsurg::clock_tick_t* m) {
        if (!has_run_ && m->tick == -1) {
            run_id_ = m->run_id;
            has_run_ = true;
        }
        if (!has_run_ || m->run_id != run_id_ || (m->tick >= 0 && m->tick < last_tick_)) return;
        clock_ = *m;
        has_clock_ = true;
        last_heard_ = std::chrono::steady_clock::now();
    }
    void on_state(const lcm::ReceiveBuffer*, const std::string&, const parsurg::operating_state_t* m) {
        state_ = *m;
    }
    void on_cp(const lcm::ReceiveBuffer*, const std::string&, const parsurg::cartesian_state_t* m) {
        tip_ = Point{m->pose.position_m[0], m->pose.position_m[1], m->pose.position_m[2]};
    }
    void on_jaw(const lcm::ReceiveBuffer*, const std::string&, const parsurg::joint_state_t* m) {
        if (!m->position.empty()) jaw_rad_ = m->position[0];
    }
    void on_detections(const lcm::ReceiveBuffer*, const std::string&,
                       const parsurg::detection_list_t* m) {
        detections_.push_back(*m);
    }
    void on_trial(const lcm::ReceiveBuffer*, const std::string&, const parsurg::trial_summary_t* m) {
        if (!has_run_ || m->run_id != run_id_) return;
        summary_ = *m;
        trial_over_ = true;
        last_heard_ = std::chrono::steady_clock::now();
    }

    // Detections of a frame after the look and before this tick (so runs do not depend on timing).
    bool usable_detections(int64_t utime) const {
        for (const auto& d : detections_)
            if (d.frame_utime > look_utime_ && d.frame_utime < utime) return true;
        return false;
    }

    // Whether the last command has completed; a fault ends the run.
    bool idle() {
        if (state_.command_id != command_id_) return false;
        if (state_.state == parsurg::operating_state_t::FAULT) {
            fail("PSM1 faulted: " + state_.reason);
            return false;
        }
        return state_.state == parsurg::operating_state_t::IDLE;
    }

    void step(int64_t utime) {
        utime_ = utime;
        switch (step_) {
            case Step::Look:
                if (look_utime_ < 0) {
                    look_utime_ = utime;
                    parsurg::capture_request_t req;
                    req.utime = utime;
                    req.requester = kPeer;
                    bus_->publish("ECM/capture", &req);
                } else if (usable_detections(utime)) {
                    choose_piece();
                }
                break;
            case Step::Open:
                if (idle()) move(Step::Above, piece_, kClearanceHeightM);
                break;
            case Step::Above:
                if (idle()) move(Step::Down, piece_, kGraspHeightM);
                break;
            case Step::Down:
                if (idle()) jaw(Step::Close, kJawClosedRad);
                break;
            case Step::Close:
                if (!idle()) break;
                if (jaw_rad_ > kJawClosedRad + kHoldingRad) {
                    move(Step::Up, piece_, kClearanceHeightM);
                } else {
                    jaw(Step::Release, kJawOpenRad);  // missed: open and look again
                }
                break;
            case Step::Up:
                if (idle()) move(Step::AboveBowl, bowl_, kClearanceHeightM);
                break;
            case Step::AboveBowl:
                if (idle()) jaw(Step::Release, kJawOpenRad);
                break;
            case Step::Release:
                if (idle()) step_ = Step::Look;
                break;
            case Step::Done:
            case Step::Failed:
                break;
        }
    }

    void choose_piece() {
        parsurg::detection_list_t latest;
        for (const auto& d : detections_)
            if (d.frame_utime > look_utime_ && d.frame_utime < utime_) latest = d;
        detections_.clear();
        look_utime_ = -1;
        for (const auto& d : latest.detections)
            if (d.label == "bowl") {
                // The bowl as seen most whole (largest area): arms may hide part of it.
                if (d.area_px2 > bowl_area_px_) {
                    bowl_area_px_ = d.area_px2;
                    bowl_ = Point{d.position_world_m[0], d.position_world_m[1], d.position_world_m[2]};
                }
            }
        if (bowl_area_px_ <= 0.0) return fail("perception has not found the bowl");
        bool found = false;
        for (const auto& d : latest.detections) {
            if (d.label.compare(0, 5, "piece") != 0) continue;
            Point p{d.position_world_m[0], d.position_world_m[1], d.position_world_m[2]};
            if (p.z - kSurfaceHeightM >= kOnSurfaceM || xy_distance(p, bowl_) <= kInBowlM) continue;
            if (!found || xy_distance(p, tip_) < xy_distance(piece_, tip_)) piece_ = p;
            found = true;
        }
        if (!found) return finish("run.finished", "done");
        if (++picks_ > kMaxPicks) return fail("too many picks");
        jaw(Step::Open, kJawOpenRad);
    }

    void move(Step next, const Point& p, double height_m) {
        parsurg::cartesian_command_t c;
        c.utime = utime_;
        c.command_id = ++command_id_;
        c.goal.position_m[0] = p.x;
        c.goal.position_m[1] = p.y;
        c.goal.position_m[2] = kSurfaceHeightM + height_m;
        for (int i = 0; i < 4; ++i) c.goal.orientation_wxyz[i] = kToolDownWxyz[i];
        bus_->publish(std::string(kArm) + "/move_cp", &c);
        step_ = next;
    }

    void jaw(Step next, double angle_rad) {
        parsurg::joint_command_t c;
        c.utime = utime_;
        c.command_id = ++command_id_;
        c.num_joints = 1;
        c.position = {angle_rad};
        bus_->publish(std::string(kArm) + "/jaw/move_jp", &c);
        step_ = next;
    }

    void fail(const std::string& reason) { finish("run.failed", reason); }

    void finish(const char* event, const std::string& reason) {
        parsurg::exec_event_t e;
        e.utime = utime_;
        e.plan = "lab_executive";
        const bool finished = event == std::string("run.finished");
        e.source_state = "";
        e.target_state = finished ? "done" : "failed";
        e.event = event;
        e.arm = "";
        // The sim learns the run's end from the kind (the event string is for people reading a log).
        e.kind = finished ? parsurg::exec_event_t::RUN_FINISHED : parsurg::exec_event_t::RUN_FAILED;
        e.reason = reason;
        bus_->publish("exec/event", &e);
        step_ = finished ? Step::Done : Step::Failed;
    }

    lcm::LCM* bus_;
    parsurg::clock_tick_t clock_{};
    bool has_clock_ = false;
    int64_t last_tick_ = -1;
    bool has_run_ = false;
    int64_t run_id_ = 0;
    int64_t utime_ = 0;
    parsurg::operating_state_t state_{};
    Point tip_{0, 0, 0};
    double jaw_rad_ = 0.0;
    std::vector<parsurg::detection_list_t> detections_;
    int64_t look_utime_ = -1;
    Point bowl_{0, 0, 0};
    double bowl_area_px_ = 0.0;
    Point piece_{0, 0, 0};
    int picks_ = 0;
    int64_t command_id_ = 0;
    Step step_ = Step::Look;
    bool trial_over_ = false;
    parsurg::trial_summary_t summary_{};
    std::chrono::steady_clock::time_point last_heard_ = std::chrono::steady_clock::now();
};

}  // namespace

int main(int argc, char** argv) {
    const std::string url = argc > 1 ? argv[1] : "";
    const double sim_timeout_s = argc > 2 ? std::atof(argv[2]) : 60.0;
    if (!(sim_timeout_s > 0.0)) {
        std::fprintf(stderr, "lab_executive: SIM_TIMEOUT_S must be a positive number of seconds\n");
        return 2;
    }
    lcm::LCM bus(url);
    if (!bus.good()) {
        std::fprintf(stderr,
                     "lab_executive: cannot open the LCM bus `%s` (if multicast is not routed: "
                     "sudo ip route add 224.0.0.0/4 dev lo)\n",
                     url.c_str());
        return 2;
    }
    LabExecutive exec(&bus);
    // Silence guard, as `parsurg exec` has: no word from the sim for sim_timeout_s ends the program.
    const auto sim_timeout = std::chrono::duration<double>(sim_timeout_s);
    while (!exec.over()) {
        if (bus.handleTimeout(50) < 0) {
            std::fprintf(stderr, "lab_executive: LCM handle failed\n");
            return 2;
        }
        if (std::chrono::steady_clock::now() - exec.last_heard() > sim_timeout) {
            std::fprintf(stderr,
                         "lab_executive: nothing from the sim on `%s` for %g s (is `parsurg sim "
                         "--peers lab,perception` running with the same --url? if it is, multicast "
                         "may not be routed: see the error `parsurg sim` printed)\n",
                         url.c_str(), sim_timeout_s);
            return 2;
        }
        exec.try_step();
    }
    const parsurg::trial_summary_t& s = exec.summary();
    std::printf("success=%d completion_time_s=%.2f items=%d/%d collisions=%d failure=%s\n",
                s.success ? 1 : 0, s.completion_time_s, s.items_done, s.items_total, s.num_collisions,
                s.failure_reason.c_str());
    return s.success ? 0 : 1;
}

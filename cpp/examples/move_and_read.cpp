// Lab-side C++ talking to parsurg over LCM with lcm-gen's own C++ headers: sends PSM1 a joint-space
// goal (PSM1/move_jp, parsurg::joint_command_t) and reads back its state (PSM1/measured_js,
// parsurg::joint_state_t). Exits 0 once a state at the goal arrives, 1 if none comes within ~10 s.
//
// Build (see cpp/examples/README.md):
//   parsurg lcm cpp-headers --out target/lcm-cpp
//   g++ -std=c++11 -I target/lcm-cpp cpp/examples/move_and_read.cpp -llcm -o target/move_and_read
// Run against parsurg (the sim, or the stand-in `parsurg lcm echo`):
//   target/move_and_read 'udpm://239.255.76.67:7667?ttl=0'
#include <cmath>
#include <cstdio>
#include <string>

#include <lcm/lcm-cpp.hpp>
#include <parsurg/joint_command_t.hpp>
#include <parsurg/joint_state_t.hpp>

namespace {

// Keeps the latest PSM1/measured_js.
struct StateListener {
    bool received = false;
    parsurg::joint_state_t state;

    void on_state(const lcm::ReceiveBuffer*, const std::string&, const parsurg::joint_state_t* msg) {
        state = *msg;
        received = true;
    }
};

}  // namespace

int main(int argc, char** argv) {
    lcm::LCM bus(argc > 1 ? argv[1] : "");
    if (!bus.good()) {
        std::fprintf(stderr, "move_and_read: cannot open the LCM bus\n");
        return 2;
    }
    StateListener listener;
    bus.subscribe("PSM1/measured_js", &StateListener::on_state, &listener);

    // Goal in the dVRK's joint order: yaw, pitch (rad), insertion (m), roll, wrist pitch, wrist yaw (rad).
    parsurg::joint_command_t goal;
    goal.utime = 0;
    goal.command_id = 1;
    goal.num_joints = 6;
    goal.position = {0.1, -0.2, 0.12, 0.3, -0.1, 0.05};

    // The other side may still be starting: repeat the goal until a state answers it.
    for (int attempt = 0; attempt < 100 && !listener.received; ++attempt) {
        bus.publish("PSM1/move_jp", &goal);
        bus.handleTimeout(100);
    }
    if (!listener.received) {
        std::fprintf(stderr, "move_and_read: no PSM1/measured_js within 10 s\n");
        return 1;
    }
    const parsurg::joint_state_t& s = listener.state;
    std::printf("PSM1/measured_js utime=%lld joints=%d", static_cast<long long>(s.utime), s.num_joints);
    bool at_goal = s.num_joints == goal.num_joints;
    for (int i = 0; i < s.num_joints; ++i) {
        std::printf(" %s=%.6f", s.name[i].c_str(), s.position[i]);
        at_goal = at_goal && std::fabs(s.position[i] - goal.position[i]) < 1e-9;
    }
    std::printf("\n");
    return at_goal ? 0 : 3;
}

//! Test binary `bus`: the bus: LCM types against lcm-gen's code, bad input, transports, event logs and their tools.
//! Generated layout: one binary per area, each file in `tests/` one module of it, so a build
//! links OpenCV, Bullet and KDL once per area instead of once per file (see tests/suite_layout.rs).

#[path = "../bus_bad_input.rs"]
mod bus_bad_input;
#[path = "../bus_golden.rs"]
mod bus_golden;
#[path = "../bus_transport.rs"]
mod bus_transport;
#[path = "../bus_transport_cpp.rs"]
mod bus_transport_cpp;
#[path = "../bus_transport_interop.rs"]
mod bus_transport_interop;
#[path = "../bus_transport_spy.rs"]
mod bus_transport_spy;
#[path = "../log_cli.rs"]
mod log_cli;
#[path = "../log_timeline.rs"]
mod log_timeline;

//! `locoman-doctor`: checks what the LocoMan stack needs from this machine and prints each
//! failure with the commands that fix it (see the `locoman_doctor` crate docs for the checks).

use std::net::Ipv4Addr;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use locoman_doctor::{lcm_url, run, Config, RealSystem};

/// Checks the multicast route and ttl of the LCM URL, the socket receive buffer, real-time
/// permissions, the arms' serial adapter, the Go1's reachability and free CPU, and prints
/// the commands that fix what fails.
#[derive(Debug, Parser)]
#[command(
    name = "locoman-doctor",
    version,
    after_help = "Exit status: 0 nothing failed (warnings allowed), 1 a check failed, 2 bad arguments."
)]
struct Cli {
    /// LCM URL the processes use (default: $LCM_DEFAULT_URL, else
    /// udpm://239.255.76.67:7667?ttl=0).
    #[arg(long, value_name = "URL")]
    lcm_url: Option<String>,
    /// The processes run on several machines: LCM traffic must leave this host (ttl=1).
    #[arg(long)]
    lan: bool,
    /// The arms' serial port (default /dev/ttyUSB0, checked only if present unless --robot).
    #[arg(long, value_name = "PATH")]
    serial: Option<PathBuf>,
    /// Ping this Go1 address (the doctor's only packet onto the network).
    #[arg(long, value_name = "ADDR")]
    go1: Option<Ipv4Addr>,
    /// This is the robot's onboard PC: the serial adapter must be there, and the Go1 at
    /// 192.168.123.10 is pinged unless --go1 names another address.
    #[arg(long)]
    robot: bool,
    /// SCHED_FIFO priority the servo loop asks for.
    #[arg(long, value_name = "N", default_value_t = 80,
          value_parser = clap::value_parser!(u8).range(1..=99))]
    rt_priority: u8,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let lcm_url = cli
        .lcm_url
        .or_else(|| {
            std::env::var("LCM_DEFAULT_URL")
                .ok()
                .filter(|u| !u.is_empty())
        })
        .unwrap_or_else(|| lcm_url::DEFAULT_URL.to_owned());
    let config = Config {
        lcm_url,
        lan: cli.lan,
        serial: cli.serial,
        robot: cli.robot,
        go1: cli.go1,
        rt_priority: cli.rt_priority,
    };
    let report = run(&RealSystem::new(), &config);
    if cli.json {
        println!("{}", report.to_json());
    } else {
        print!("{}", report.to_text());
    }
    if report.passed() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

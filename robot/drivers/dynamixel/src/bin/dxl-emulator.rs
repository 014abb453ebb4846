//! Serves emulated XC330-T288-T servos on a new pseudo-terminal and prints its path on the
//! first line of stdout; runs until stdin closes (or for `--seconds`).

use std::io::{BufRead, Write};
use std::time::Duration;

use clap::Parser;
use locoman_dynamixel::{Emulator, EmulatorConfig};

#[derive(Parser, Debug)]
#[command(about = "Emulated Dynamixel X-series servos on a pty")]
struct Args {
    /// Servo IDs to emulate.
    #[arg(long, value_delimiter = ',', default_value = "1,2,3,4,5,6,7,8")]
    ids: Vec<u8>,
    /// Raise these Hardware Error Status bits on `--fault-id` at start (e.g. 32 = overload).
    #[arg(long, default_value_t = 0)]
    fault_bits: u8,
    /// Servo that gets `--fault-bits`.
    #[arg(long, default_value_t = 0)]
    fault_id: u8,
    /// Exit after this many seconds instead of waiting for stdin to close.
    #[arg(long)]
    seconds: Option<f64>,
}

fn main() {
    let args = Args::parse();
    let emu = match Emulator::spawn_pty(&args.ids, EmulatorConfig::default()) {
        Ok(e) => e,
        Err(e) => {
            eprintln!("dxl-emulator: cannot create a pty: {e}");
            std::process::exit(1);
        }
    };
    if args.fault_bits != 0 {
        emu.set_hardware_error(args.fault_id, args.fault_bits);
    }
    println!("{}", emu.slave_path().unwrap_or_default());
    let _ = std::io::stdout().flush();
    match args.seconds {
        Some(s) => std::thread::sleep(Duration::from_secs_f64(s.max(0.0))),
        None => {
            // A command line on stdin: "fault ID BITS" raises a hardware error.
            for line in std::io::stdin().lock().lines().map_while(Result::ok) {
                let w: Vec<&str> = line.split_whitespace().collect();
                if let ["fault", id, bits] = w[..] {
                    if let (Ok(id), Ok(bits)) = (id.parse(), bits.parse()) {
                        emu.set_hardware_error(id, bits);
                        println!("ok");
                        let _ = std::io::stdout().flush();
                    }
                }
            }
        }
    }
    if let Err(e) = emu.stop() {
        eprintln!("dxl-emulator: {e}");
    }
}

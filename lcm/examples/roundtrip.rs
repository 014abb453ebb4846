//! Publishes a message and receives it back, printing what arrived.
//!
//! ```sh
//! cargo run -p lcm --example roundtrip                 # in-process (memq://)
//! cargo run -p lcm --example roundtrip -- udpm://239.255.76.67:7667?ttl=0
//! ```
//!
//! The binary needs no `LD_LIBRARY_PATH`: it carries an rpath to liblcm's directory.

use std::time::Duration;

use clap::Parser;

/// Publishes a message and receives it back.
#[derive(Debug, Parser)]
struct Args {
    /// LCM URL
    #[arg(default_value = "memq://")]
    url: String,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let url = Args::parse().url;
    let lcm = lcm::Lcm::new(Some(&url))?;
    let (tx, rx) = std::sync::mpsc::channel();
    lcm.subscribe_raw("EXAMPLE", move |m| {
        let _ = tx.send((m.channel.to_owned(), m.data.to_vec()));
    })?;
    lcm.publish("EXAMPLE", b"hello from lcm")?;
    if !lcm.handle_timeout(Duration::from_secs(2))? {
        return Err("no message arrived within 2 s".into());
    }
    let (channel, data) = rx.try_recv()?;
    println!(
        "received {:?} on {channel} via {url} (LD_LIBRARY_PATH {}; liblcm {} from {})",
        String::from_utf8_lossy(&data),
        if std::env::var_os("LD_LIBRARY_PATH").is_some() {
            "set"
        } else {
            "unset"
        },
        lcm::build_info::VERSION,
        lcm::build_info::LIB_DIR,
    );
    Ok(())
}

//! Free CPU for the servo and controller loops: the load average against the number of
//! CPUs, and the CPUs isolated from the scheduler (`isolcpus=`) that a loop can be pinned to.

use std::path::Path;

use crate::report::{Check, Status};
use crate::system::System;
use crate::Config;

const ID: &str = "cpu";
const TITLE: &str = "free CPU";

/// The share of the CPUs the 1-minute load may take before the loops are starved of them.
pub const LOAD_WARN_FRACTION: f64 = 0.7;

/// Parses a kernel CPU list (`0-2,5`) into CPU numbers; `None` when it is not one.
pub fn parse_cpu_list(text: &str) -> Option<Vec<u32>> {
    let mut cpus = Vec::new();
    for part in text.trim().split(',').filter(|p| !p.is_empty()) {
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (u32, u32) = (a.parse().ok()?, b.parse().ok()?);
                if b < a || b - a > 4096 {
                    return None;
                }
                cpus.extend(a..=b);
            }
            None => cpus.push(part.parse().ok()?),
        }
    }
    Some(cpus)
}

/// The 1-minute load average is below 0.7 × the number of CPUs; names the isolated CPUs.
pub fn cpu(sys: &dyn System, _cfg: &Config) -> Check {
    let load = sys
        .read_to_string(Path::new("/proc/loadavg"))
        .ok()
        .and_then(|t| t.split_whitespace().next()?.parse::<f64>().ok());
    let cpus = sys.read_to_string(Path::new("/proc/stat")).ok().map(|t| {
        t.lines()
            .filter(|l| {
                l.strip_prefix("cpu")
                    .is_some_and(|rest| rest.starts_with(|c: char| c.is_ascii_digit()))
            })
            .count()
    });
    let (Some(load), Some(cpus)) = (load, cpus.filter(|&n| n > 0)) else {
        return Check::new(
            ID,
            TITLE,
            Status::Warn,
            "cannot read the load average (/proc/loadavg) or the CPUs (/proc/stat)".to_owned(),
        );
    };
    let isolated = sys
        .read_to_string(Path::new("/sys/devices/system/cpu/isolated"))
        .ok()
        .and_then(|t| parse_cpu_list(&t))
        .unwrap_or_default();
    let pin = match isolated.as_slice() {
        [] => "no CPU is isolated (isolcpus= on the kernel command line reserves one for the \
               servo loop)"
            .to_owned(),
        list => {
            let names: Vec<String> = list.iter().map(u32::to_string).collect();
            format!(
                "isolated CPU(s) {}: the servo loop can be pinned there (taskset -c {} \
                 locoman-robot ...)",
                names.join(","),
                names[names.len() - 1]
            )
        }
    };
    let limit = LOAD_WARN_FRACTION * cpus as f64;
    let found = format!("load average {load:.2} on {cpus} CPU(s); {pin}");
    if load >= limit {
        Check::new(
            ID,
            TITLE,
            Status::Warn,
            format!(
                "{found}.\nThe load is at least {LOAD_WARN_FRACTION} × {cpus} = {limit:.2}: the \
                 servo and controller loops compete for the CPUs and miss their periods"
            ),
        )
        .with_fix(["top -b -n 1 -o %CPU | head -n 15   # what takes the CPUs"])
    } else {
        Check::new(ID, TITLE, Status::Ok, found)
    }
}

#[cfg(test)]
mod tests {
    use super::parse_cpu_list;

    #[test]
    fn cpu_lists_with_ranges_and_singles() {
        assert_eq!(parse_cpu_list("2-3,5\n"), Some(vec![2, 3, 5]));
        assert_eq!(parse_cpu_list("\n"), Some(vec![]));
        assert_eq!(parse_cpu_list("x"), None);
        assert_eq!(parse_cpu_list("3-1"), None);
    }
}

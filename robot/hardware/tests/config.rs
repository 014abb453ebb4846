//! The configuration files of the repository parse, and every kind of mistake is refused with
//! the key and the reason.

use std::path::Path;

use locoman_hardware::config::{
    ClockKind, ConfigError, HardwareConfig, LegInterface, OnStop, PdSite, FOOT_FORCE_N_PER_COUNT,
};

fn repo_config(name: &str) -> HardwareConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config")
        .join(name);
    HardwareConfig::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn the_real_robot_and_the_emulator_configurations_load() {
    let real = repo_config("locoman.toml");
    assert_eq!(real.legs.interface, LegInterface::Go1Udp);
    let go1 = real.legs.go1.as_ref().unwrap();
    assert_eq!(go1.robot.to_string(), "192.168.123.10:8007");
    assert_eq!(go1.local.port(), 8080);
    assert_eq!(real.arms.port, "/dev/ttyUSB0");
    assert_eq!(real.arms.baud, 1_000_000);
    assert_eq!(real.arms.bus, locoman_dynamixel::ArmConfig::default());
    assert_eq!(real.clock.kind, ClockKind::Monotonic);
    assert_eq!(real.foot_force_scale, FOOT_FORCE_N_PER_COUNT);

    let emu = repo_config("emulator.toml");
    assert_eq!(
        emu.legs.go1.as_ref().unwrap().robot.to_string(),
        "127.0.0.1:8007"
    );
    assert_eq!(emu.arms.port, "/tmp/locoman-emulator-serial");
    assert_eq!(emu.clock.kind, ClockKind::Lockstep);
    assert_eq!(emu.legs.pd, PdSite::Motor);
    assert_eq!(emu.arms.on_stop, OnStop::Hold);
}

fn refused(text: &str) -> ConfigError {
    HardwareConfig::from_toml_str(text, "bad.toml").unwrap_err()
}

const GO1: &str = "[legs]\ninterface = \"go1_udp\"\n[legs.go1]\n";

#[test]
fn an_unknown_key_is_refused_by_name() {
    let e = refused(&format!("{GO1}reply_timeout = 5\n"));
    let text = e.to_string();
    assert!(
        text.contains("bad.toml") && text.contains("reply_timeout"),
        "{text}"
    );
    let e = refused(&format!("{GO1}[arms]\nbaudrate = 57600\n"));
    assert!(e.to_string().contains("baudrate"), "{e}");
}

#[test]
fn an_unknown_interface_is_refused() {
    let e = refused("[legs]\ninterface = \"ethercat\"\n");
    let text = e.to_string();
    assert!(
        text.contains("ethercat") && text.contains("go1_udp"),
        "{text}"
    );
    let e = refused("[legs]\ninterface = \"mit_can\"\n");
    assert_eq!(
        e,
        ConfigError::Invalid {
            file: "bad.toml".into(),
            key: "legs.can".into(),
            reason: "missing: interface = \"mit_can\" needs a [legs.can] table".into()
        }
    );
}

#[test]
fn bad_and_duplicate_ids_are_refused_naming_the_id() {
    let can = "[legs]\ninterface = \"mit_can\"\n[legs.can]\ninterface = \"can0\"\n";
    let e = refused(&format!(
        "{can}ids = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 3]\n"
    ));
    assert_eq!(
        e.to_string(),
        "bad.toml: legs.can.ids: CAN id 3 appears twice"
    );
    let e = refused(&format!(
        "{can}ids = [0, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]\n"
    ));
    assert!(e.to_string().contains("CAN id 0"), "{e}");

    let e = refused(&format!(
        "{GO1}[arms.bus]\nids = [1, 2, 3, 4, 5, 6, 7, 1]\n"
    ));
    assert_eq!(
        e.to_string(),
        "bad.toml: arms.bus.ids: servo ID 1 appears twice"
    );
    let e = refused(&format!(
        "{GO1}[arms.bus]\nids = [1, 2, 3, 4, 5, 6, 7, 253]\n"
    ));
    assert!(e.to_string().contains("ID 253"), "{e}");
    // A value that does not fit the type at all is a parse error naming the key.
    let e = refused(&format!(
        "{GO1}[arms.bus]\nids = [1, 2, 3, 4, 5, 6, 7, 300]\n"
    ));
    assert!(e.to_string().contains("ids"), "{e}");
}

#[test]
fn values_out_of_range_name_the_key_and_the_range() {
    for (extra, key) in [
        (
            "[legs.go1]\nreply_timeout_us = 50\n",
            "legs.go1.reply_timeout_us",
        ),
        ("[legs.go1]\npower_level = 11\n", "legs.go1.power_level"),
        (
            "[legs.go1]\n[checks]\nmin_battery_percent = 101\n",
            "checks.min_battery_percent",
        ),
        (
            "[legs.go1]\n[checks]\nposition_margin = 1.0\n",
            "checks.position_margin",
        ),
        (
            "[legs.go1]\n[arms]\ncycle_period_us = 10\n",
            "arms.cycle_period_us",
        ),
        (
            "[legs.go1]\n[arms.bus]\ngoal_current_ma = 2000\n",
            "arms.bus.goal_current_ma",
        ),
        (
            "sign = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.5]\n[legs.go1]\n",
            "legs.sign",
        ),
    ] {
        let text = format!("foot_force_scale = 0.1\n[legs]\ninterface = \"go1_udp\"\n{extra}");
        match refused(&text) {
            ConfigError::Invalid { key: k, reason, .. } => {
                assert_eq!(k, key, "{reason}");
                assert!(!reason.is_empty());
            }
            other => panic!("{key}: {other}"),
        }
    }
}

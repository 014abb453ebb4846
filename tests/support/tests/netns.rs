//! The namespace helper's own behaviour: a failing or missing child test fails the parent, and
//! the macro runs its test in a private namespace with the multicast route.

use locoman_test_support::in_netns;
use locoman_test_support::netns::{self, Setup};

#[test]
fn fails_inside_loopback_only_namespace() {
    // Passes when run normally; fails inside the namespace `failing_child_fails_the_parent` makes.
    assert!(
        !netns::inside(Setup::LoopbackOnly),
        "deliberate failure inside the namespace"
    );
}

#[test]
#[should_panic(expected = "failed inside its private network namespace")]
fn failing_child_fails_the_parent() {
    netns::enter_or_reexec_with("fails_inside_loopback_only_namespace", Setup::LoopbackOnly);
}

#[test]
#[should_panic(expected = "matched no test")]
fn misspelled_test_name_fails_the_parent() {
    netns::enter_or_reexec_with("no_such_test", Setup::LoopbackOnly);
}

#[test]
fn namespace_is_private_and_has_the_multicast_route() {
    in_netns!();
    let links = std::fs::read_to_string("/proc/net/dev").unwrap();
    let ifaces: Vec<&str> = links
        .lines()
        .skip(2)
        .filter_map(|l| l.split(':').next())
        .map(str::trim)
        .collect();
    assert_eq!(ifaces, ["lo"], "only loopback in a private namespace");
    let sock = std::net::UdpSocket::bind("0.0.0.0:0").unwrap();
    sock.connect(("239.255.76.67", 7667))
        .expect("multicast route inside the namespace");
}

mod inner {
    #[test]
    fn a_test_inside_a_module_is_found_by_its_full_path() {
        locoman_test_support::in_netns!(locoman_test_support::netns::Setup::LoopbackOnly);
        assert!(locoman_test_support::netns::inside(
            locoman_test_support::netns::Setup::LoopbackOnly
        ));
    }
}

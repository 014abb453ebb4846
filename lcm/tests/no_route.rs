//! Without a multicast route, `Lcm::new` says how to add one.

use lcm::{Error, Lcm};
use locoman_test_support::netns::Setup;

#[test]
fn no_multicast_route_gives_the_fix() {
    // A private namespace with only `lo` up: no route to 224.0.0.0/4.
    locoman_test_support::in_netns!(Setup::LoopbackOnly);
    let err = Lcm::new(None).unwrap_err();
    let text = err.to_string();
    match &err {
        Error::NoMulticastRoute { group, port, .. } => {
            assert_eq!(*group, lcm::DEFAULT_GROUP);
            assert_eq!(*port, lcm::DEFAULT_PORT);
        }
        other => panic!("expected NoMulticastRoute, got {other:?}"),
    }
    assert!(text.contains("ip route add 224.0.0.0/4 dev lo"), "{text}");
    assert!(text.contains("ip link set lo multicast on"), "{text}");
    assert!(text.contains(lcm::MULTICAST_ROUTE_FIX), "{text}");

    // Other groups too; non-multicast providers still work.
    let err = Lcm::new(Some("udpm://239.255.10.10:7700?ttl=0")).unwrap_err();
    assert!(matches!(err, Error::NoMulticastRoute { .. }), "{err:?}");
    Lcm::new(Some("memq://")).unwrap();
}

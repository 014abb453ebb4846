#![no_main]
//! The `param_request_t` decoder under libFuzzer (see the `locoman_fuzz` crate docs).

use locoman_fuzz::locoman::param_request_t as T;

libfuzzer_sys::fuzz_target!(|data: &[u8]| locoman_fuzz::check::<T>(data));

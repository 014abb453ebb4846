//! The client side of the controller's parameter service (feature `cli`): requests on
//! LOCOMAN_PARAM_REQUEST, answers on LOCOMAN_PARAM_RESPONSE (`param_request_t`,
//! `param_response_t`; the controller's side is `locoman_controller::params`). The
//! `locoman-param` binary and the closed-loop tests use it.
//!
//! ```no_run
//! use std::time::Duration;
//! use locoman_operator::param::ParamClient;
//!
//! let mut client = ParamClient::new(None, "example").unwrap();
//! let answer = client.set("gait.swing_height", &[0.1], Duration::from_secs(1)).unwrap();
//! println!("in force from tick {}", answer.applied_tick);
//! ```

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crossbeam_channel::Receiver;
use locoman_types::channels;
use locoman_types::locoman::{param_request_t, param_response_t};

/// A request that got no (complete) answer, or a refusal.
#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    #[error(
        "no controller answered on {url} within {timeout:?}: is locoman-controller running on \
         this LCM URL?"
    )]
    NoAnswer { url: String, timeout: Duration },
    #[error("the list was cut short: {got} of {count} parameters arrived within {timeout:?}")]
    Incomplete {
        got: usize,
        count: usize,
        timeout: Duration,
    },
    #[error("refused: {reason}")]
    Refused { status: i8, reason: String },
    #[error("LCM: {0}")]
    Lcm(#[from] lcm::Error),
}

/// A client of the parameter service, with its own id and request numbers.
#[derive(Debug)]
pub struct ParamClient {
    lcm: lcm::Lcm,
    _sub: lcm::Subscription,
    answers: Receiver<param_response_t>,
    client_id: String,
    seq: i64,
}

impl ParamClient {
    /// A client on `url` (`None`: the default URL) that names itself `client_id` in its
    /// requests (the controller echoes it, and the log keeps it).
    pub fn new(url: Option<&str>, client_id: &str) -> Result<ParamClient, lcm::Error> {
        let lcm = lcm::Lcm::new(url)?;
        let (sub, answers) =
            lcm.subscribe_channel::<param_response_t>(channels::PARAM_RESPONSE, 4096)?;
        lcm.set_queue_capacity(&sub, 4096)?;
        Ok(ParamClient {
            lcm,
            _sub: sub,
            answers,
            client_id: client_id.to_owned(),
            seq: 0,
        })
    }

    /// The value in force of `name`, its range and whether it is live.
    pub fn get(&mut self, name: &str, timeout: Duration) -> Result<param_response_t, ParamError> {
        self.one(param_request_t::KIND_GET, name, &[], timeout)
    }

    /// Changes `name` to `values`; the answer comes after the first tick that ran with it.
    pub fn set(
        &mut self,
        name: &str,
        values: &[f64],
        timeout: Duration,
    ) -> Result<param_response_t, ParamError> {
        self.one(param_request_t::KIND_SET, name, values, timeout)
    }

    /// Every parameter, in the controller's order.
    pub fn list(&mut self, timeout: Duration) -> Result<Vec<param_response_t>, ParamError> {
        self.request(param_request_t::KIND_LIST, "", &[], timeout)
    }

    /// The configuration in force, as the text of a configuration file.
    pub fn dump(&mut self, timeout: Duration) -> Result<String, ParamError> {
        Ok(self.one(param_request_t::KIND_DUMP, "", &[], timeout)?.text)
    }

    fn one(
        &mut self,
        kind: i8,
        name: &str,
        values: &[f64],
        timeout: Duration,
    ) -> Result<param_response_t, ParamError> {
        let mut answers = self.request(kind, name, values, timeout)?;
        Ok(answers.remove(0))
    }

    /// Sends one request and collects its answers (LIST: `count` of them); a refusal is an
    /// error.
    fn request(
        &mut self,
        kind: i8,
        name: &str,
        values: &[f64],
        timeout: Duration,
    ) -> Result<Vec<param_response_t>, ParamError> {
        self.seq += 1;
        let req = param_request_t {
            version: param_request_t::VERSION,
            utime: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_micros() as i64),
            client_id: self.client_id.clone(),
            seq: self.seq,
            kind,
            name: name.to_owned(),
            num_values: values.len() as i32,
            values: values.to_vec(),
        };
        // Answers to earlier requests that timed out are not this one's.
        while self.answers.try_recv().is_ok() {}
        self.lcm.publish_message(channels::PARAM_REQUEST, &req)?;
        let deadline = Instant::now() + timeout;
        let mut got: Vec<param_response_t> = Vec::new();
        loop {
            let now = Instant::now();
            if now >= deadline {
                return Err(match got.first() {
                    None => ParamError::NoAnswer {
                        url: self.lcm.url().to_owned(),
                        timeout,
                    },
                    Some(first) => ParamError::Incomplete {
                        got: got.len(),
                        count: first.count.max(0) as usize,
                        timeout,
                    },
                });
            }
            self.lcm.handle_timeout(deadline - now)?;
            for a in self.answers.try_iter() {
                if a.client_id != self.client_id || a.seq != self.seq {
                    continue;
                }
                if a.status != param_response_t::STATUS_OK {
                    return Err(ParamError::Refused {
                        status: a.status,
                        reason: a.reason,
                    });
                }
                got.push(a);
            }
            if let Some(first) = got.first() {
                if got.len() >= first.count.max(1) as usize {
                    got.sort_by_key(|a| a.index);
                    return Ok(got);
                }
            }
        }
    }
}

/// A value as the configuration file writes it: `0.08`, `[0.06, 0.06, 0.2]`.
pub fn format_values(values: &[f64]) -> String {
    let one = |x: &f64| format!("{x:?}");
    match values {
        [x] => one(x),
        xs => format!("[{}]", xs.iter().map(one).collect::<Vec<_>>().join(", ")),
    }
}

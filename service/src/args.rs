//! The command-line flags of the transports that the programs share (feature `cli`),
//! declared once: `pendubot-adrc-service` and `pendubot run` flatten them into their
//! own arguments with `#[command(flatten)]`. A flag only one program has (the
//! server's `--listen`, `--config`, `--multicast-scouting`; `pendubot run`'s
//! `--zenoh-config`), and `--busy-poll`, whose reach differs from program to program,
//! stay in the programs. [`SecondsRange`] declares the accepted range of a flag
//! given in seconds.

use std::time::Duration;

use clap::Args;

use crate::iox::Iceoryx2Options;
use crate::zenoh_config::ZenohOptions;

/// The accepted range of a flag given in seconds, declared with the flag: its
/// parser ([`SecondsRange::parse`], a clap `value_parser`) refuses NaN, ±∞ and
/// every value outside, with a message that says the range, so that no absurd
/// value reaches a `Duration` (which would panic) or a loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondsRange {
    /// The smallest value (s).
    pub min: f64,
    /// The largest value (s).
    pub max: f64,
    /// The range for people (e.g. `1 ms to 1 day`).
    pub words: &'static str,
}

/// `pendubot-adrc-service --session-timeout`: 1 ms to 1 day.
pub const SESSION_TIMEOUT: SecondsRange = SecondsRange {
    min: 1e-3,
    max: 86_400.0,
    words: "1 ms to 1 day",
};

/// A client's `--service-timeout` (`pendubot run`): 1 ms to 1 day.
pub const SERVICE_TIMEOUT: SecondsRange = SecondsRange {
    min: 1e-3,
    max: 86_400.0,
    words: "1 ms to 1 day",
};

impl SecondsRange {
    /// `value` if it lies in the range, else why not.
    pub fn check(self, value: f64) -> Result<f64, String> {
        if value >= self.min && value <= self.max {
            Ok(value)
        } else {
            Err(format!(
                "must be a number of seconds from {} to {} ({}), got {value:?}",
                self.min, self.max, self.words
            ))
        }
    }

    /// Reads a flag's text: a number of seconds in the range.
    pub fn parse(self, text: &str) -> Result<f64, String> {
        let value: f64 = text
            .trim()
            .parse()
            .map_err(|_| format!("must be a number of seconds, got {text:?}"))?;
        self.check(value)
    }

    /// A checked value as a `Duration` (every value of the range is one).
    pub fn duration(self, value: f64) -> Result<Duration, String> {
        Duration::try_from_secs_f64(self.check(value)?).map_err(|e| e.to_string())
    }
}

/// The zenoh flags: `--connect`, `--zenoh-lowlatency`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Args)]
pub struct ZenohArgs {
    /// zenoh endpoint to connect to, repeatable (a client: the service's, default
    /// tcp/127.0.0.1:7447; the service: e.g. a router's).
    #[arg(long)]
    pub connect: Vec<String>,
    /// Offer zenoh's low-latency transport (negotiated: a connection uses it if the
    /// other side offers it too).
    #[arg(long)]
    pub zenoh_lowlatency: bool,
}

impl ZenohArgs {
    /// The zenoh options these flags give; the rest are the defaults.
    pub fn options(&self) -> ZenohOptions {
        ZenohOptions {
            connect: self.connect.clone(),
            lowlatency: self.zenoh_lowlatency,
            ..ZenohOptions::default()
        }
    }
}

/// The iceoryx2 flags: `--iceoryx2-prefix`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Args)]
pub struct Iceoryx2Args {
    /// iceoryx2 prefix of every shared-memory file: the same for the service and its
    /// clients, different for unrelated setups.
    #[arg(long)]
    pub iceoryx2_prefix: Option<String>,
}

impl Iceoryx2Args {
    /// The iceoryx2 options these flags give; the rest are the defaults.
    pub fn options(&self) -> Iceoryx2Options {
        Iceoryx2Options {
            prefix: self.iceoryx2_prefix.clone(),
            ..Iceoryx2Options::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Program {
        #[command(flatten)]
        zenoh: ZenohArgs,
        #[command(flatten)]
        iceoryx2: Iceoryx2Args,
    }

    #[test]
    fn seconds_outside_their_range_are_refused() {
        for range in [SESSION_TIMEOUT, SERVICE_TIMEOUT] {
            for good in ["0.001", "5", "86400", " 2.5 "] {
                assert!(range.parse(good).is_ok(), "{good}");
            }
            for bad in [
                "NaN", "nan", "inf", "-inf", "1e30", "1e300", "-1", "0", "-0", "1e-300", "86400.1", "", "x",
            ] {
                let e = range.parse(bad).unwrap_err();
                assert!(e.contains("must be a number of seconds"), "{bad}: {e}");
            }
            assert_eq!(range.duration(5.0), Ok(Duration::from_secs(5)));
            assert!(range.duration(1e30).is_err());
        }
        assert_eq!(
            SESSION_TIMEOUT.parse("1e30").unwrap_err(),
            "must be a number of seconds from 0.001 to 86400 (1 ms to 1 day), got 1e30"
        );
    }

    #[test]
    fn the_flags_give_the_options() {
        let p = Program::try_parse_from([
            "p",
            "--connect",
            "tcp/10.0.0.1:7447",
            "--connect",
            "unixsock-stream//tmp/a.sock",
            "--zenoh-lowlatency",
            "--iceoryx2-prefix",
            "rig_",
        ])
        .unwrap();
        let z = p.zenoh.options();
        assert_eq!(z.connect, ["tcp/10.0.0.1:7447", "unixsock-stream//tmp/a.sock"]);
        assert!(z.lowlatency && !z.busy_poll && !z.multicast_scouting);
        assert!(z.listen.is_empty() && z.config_file.is_none());
        let i = p.iceoryx2.options();
        assert_eq!(i.prefix.as_deref(), Some("rig_"));
        assert!(!i.busy_poll);
        let none = Program::try_parse_from(["p"]).unwrap();
        assert_eq!(
            (none.zenoh, none.iceoryx2),
            (ZenohArgs::default(), Iceoryx2Args::default())
        );
    }
}

//! The command-line flags of the transports that the programs share (feature `cli`),
//! declared once: `pendubot-adrc-service` and `pendubot run` flatten them into their
//! own arguments with `#[command(flatten)]`. A flag only one program has (the
//! server's `--listen`, `--config`, `--multicast-scouting`; `pendubot run`'s
//! `--zenoh-config`), and `--busy-poll`, whose reach differs from program to program,
//! stay in the programs.

use clap::Args;

use crate::iox::Iceoryx2Options;
use crate::zenoh_config::ZenohOptions;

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

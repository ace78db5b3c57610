//! Errors of the LCM transport, and the diagnosis of a failed `lcm_create`: liblcm returns only NULL,
//! so the URL is checked and the network probed here to say why and how to fix it.

use std::net::{Ipv4Addr, SocketAddr, TcpStream, ToSocketAddrs, UdpSocket};
use std::path::Path;
use std::time::Duration;

/// Everything the transport can report.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("cannot open the LCM bus `{url}`: {reason}\n  fix: {fix}")]
    Create {
        url: String,
        reason: String,
        fix: String,
    },
    #[error("channel name `{channel}` is not usable: {reason}")]
    BadChannel {
        channel: String,
        reason: &'static str,
    },
    #[error("subscription pattern `{pattern}` is not usable: {reason}")]
    BadPattern {
        pattern: String,
        reason: &'static str,
    },
    #[error("message of {len} bytes on `{channel}` exceeds LCM's limit of {max} bytes")]
    TooLarge {
        channel: String,
        len: usize,
        max: usize,
    },
    #[error("publishing {len} bytes on `{channel}` over `{url}` failed (liblcm lcm_publish returned an error; for tcpq://, is the hub still running?)")]
    Publish {
        url: String,
        channel: String,
        len: usize,
    },
    #[error("receiving on `{url}` failed (liblcm lcm_handle returned {code}; for file:// this is the end of the log)")]
    Handle { url: String, code: i32 },
    #[error("the handler subscribed to `{pattern}` panicked on a message on `{channel}`: {message} (it is disabled)")]
    HandlerPanicked {
        pattern: String,
        channel: String,
        message: String,
    },
    #[error("the bus `{url}` has no connection (for tcpq://: the LCM TCP hub is gone; restart it and reopen the bus)")]
    Disconnected { url: String },
    #[error("handle_timeout was called from inside a message handler of the bus `{url}`")]
    ReentrantHandle { url: String },
    #[error("no live subscription #{id} on this bus")]
    UnknownSubscription { id: u64 },
}

const EXAMPLES: &str =
    "use memq:// (one process), udpm://239.255.76.67:7667?ttl=0 (local multicast), \
                        tcpq://HOST:PORT (an LCM TCP hub) or file:///PATH?mode=r|w (an event log)";
const MULTICAST_ROUTE_FIX: &str =
    "add a multicast route, e.g. `sudo ip route add 224.0.0.0/4 dev lo` for one machine \
     (or `dev eth0` for a LAN), and let UDP multicast through the firewall";

/// `key=value` options of a URL, in order.
type UrlOptions<'a> = Vec<(&'a str, &'a str)>;

/// `(provider, target, options)` of `PROVIDER://TARGET?K=V&K=V`, split the way liblcm does.
fn split_url(url: &str) -> Option<(&str, &str, UrlOptions<'_>)> {
    let (provider, rest) = url.split_once("://")?;
    let (target, options) = rest.split_once('?').unwrap_or((rest, ""));
    let options = options
        .split(['&', ','])
        .filter(|o| !o.is_empty())
        .map(|o| o.split_once('=').unwrap_or((o, "")))
        .collect();
    Some((provider, target, options))
}

/// Options liblcm would silently ignore or misread (a misspelt `recv_buf_size` drops every large frame):
/// `Err((reason, fix))` before `lcm_create` is even tried.
pub fn check_url_options(url: &str) -> Result<(), (String, String)> {
    let Some((provider, _, options)) = split_url(url) else {
        return Ok(());
    };
    let (known, fix): (&[&str], &str) = match provider {
        "udpm" => (
            &["ttl", "recv_buf_size"],
            "udpm:// options are ttl=N (0: this host only) and recv_buf_size=BYTES",
        ),
        "file" => (
            &["mode", "speed", "start_timestamp"],
            "file:// options are mode=r|w, speed=X, start_timestamp=USEC",
        ),
        _ => return Ok(()),
    };
    for (key, value) in options {
        if !known.contains(&key) {
            return Err((format!("{provider}:// has no option `{key}`"), fix.into()));
        }
        let numeric = match key {
            "ttl" => value.parse::<u8>().is_ok(),
            "recv_buf_size" | "start_timestamp" => value.parse::<u64>().is_ok(),
            "speed" => value.parse::<f64>().is_ok(),
            _ => true,
        };
        if !numeric {
            return Err((
                format!("option `{key}={value}` is not a number in range"),
                fix.into(),
            ));
        }
    }
    Ok(())
}

/// Why `lcm_create(url)` returned NULL and what to do: `(reason, fix)`.
pub fn diagnose_create_failure(url: &str) -> (String, String) {
    let Some((provider, target, options)) = split_url(url) else {
        return (
            "it is not an LCM URL (expected PROVIDER://TARGET?OPTIONS)".into(),
            EXAMPLES.into(),
        );
    };
    match provider {
        "memq" => (
            "liblcm's memq provider did not start (see liblcm's message above)".into(),
            "memq:// takes no target or options; check the process's open-file limit (it opens a pipe)".into(),
        ),
        "udpm" => diagnose_udpm(target),
        "tcpq" => diagnose_tcpq(target),
        "file" => diagnose_file(target, &options),
        other => (format!("liblcm has no provider `{other}`"), EXAMPLES.into()),
    }
}

fn diagnose_udpm(target: &str) -> (String, String) {
    let (addr, port) = target.split_once(':').unwrap_or((target, "7667"));
    let addr = if addr.is_empty() {
        "239.255.76.67"
    } else {
        addr
    };
    let group: Ipv4Addr = match addr.parse() {
        Ok(a) if Ipv4Addr::is_multicast(&a) => a,
        _ => {
            return (
                format!("`{addr}` is not an IPv4 multicast address (224.0.0.0–239.255.255.255)"),
                "use an address such as 239.255.76.67".into(),
            )
        }
    };
    let port: u16 = match port.parse() {
        Ok(p) if p > 0 => p,
        _ => {
            return (
                format!("`{port}` is not a UDP port"),
                "use a port such as 7667 (tests: a private one)".into(),
            )
        }
    };
    explain_udpm_probe(group, port, probe_multicast(group))
}

/// What joining the multicast group from Rust showed.
#[derive(Debug)]
pub enum MulticastProbe {
    /// Joining failed (ENODEV: no route for the group).
    JoinFailed(std::io::Error),
    /// Joined; a datagram sent to the group came back (or not).
    Joined { looped_back: bool },
}

fn probe_multicast(group: Ipv4Addr) -> MulticastProbe {
    let probe = || -> std::io::Result<bool> {
        let socket = UdpSocket::bind((Ipv4Addr::UNSPECIFIED, 0))?;
        socket.join_multicast_v4(&group, &Ipv4Addr::UNSPECIFIED)?;
        socket.set_multicast_loop_v4(true)?;
        socket.set_multicast_ttl_v4(0)?;
        socket.set_read_timeout(Some(Duration::from_millis(200)))?;
        let port = socket.local_addr()?.port();
        socket.send_to(b"parsurg-probe", (group, port))?;
        let mut buf = [0u8; 32];
        Ok(socket
            .recv_from(&mut buf)
            .is_ok_and(|(n, _)| &buf[..n] == b"parsurg-probe"))
    };
    match probe() {
        Ok(looped_back) => MulticastProbe::Joined { looped_back },
        Err(e) => MulticastProbe::JoinFailed(e),
    }
}

/// Turns a probe into `(reason, fix)`; separate from the probe so every branch is testable.
pub fn explain_udpm_probe(group: Ipv4Addr, port: u16, probe: MulticastProbe) -> (String, String) {
    match probe {
        MulticastProbe::JoinFailed(e) if e.raw_os_error() == Some(libc::ENODEV) => (
            format!("this host has no route for multicast group {group} (joining it failed: {e})"),
            MULTICAST_ROUTE_FIX.into(),
        ),
        MulticastProbe::JoinFailed(e) => (format!("joining multicast group {group} failed: {e}"), MULTICAST_ROUTE_FIX.into()),
        MulticastProbe::Joined { looped_back: false } => (
            format!("multicast packets sent to {group} do not come back (liblcm's self test fails)"),
            MULTICAST_ROUTE_FIX.into(),
        ),
        MulticastProbe::Joined { looped_back: true } => (
            format!("liblcm could not open UDP port {port} for {group} (multicast itself works here)"),
            format!("see liblcm's message above; check that port {port} is free for reuse, or pick another port"),
        ),
    }
}

fn diagnose_tcpq(target: &str) -> (String, String) {
    let target = if target.is_empty() {
        "localhost:7700"
    } else {
        target
    };
    let with_port = if target.contains(':') {
        target.to_owned()
    } else {
        format!("{target}:7700")
    };
    let addrs: Vec<SocketAddr> = match with_port.to_socket_addrs() {
        Ok(a) => a.collect(),
        Err(e) => {
            return (
                format!("cannot resolve `{with_port}`: {e}"),
                "use tcpq://HOST:PORT with a reachable host".into(),
            )
        }
    };
    let port = addrs.first().map_or(7700, SocketAddr::port);
    let hub = format!(
        "start an LCM TCP hub there: `java -cp /usr/share/java/lcm.jar lcm.lcm.TCPService {port}`"
    );
    match addrs
        .iter()
        .find_map(|a| TcpStream::connect_timeout(a, Duration::from_millis(500)).err())
    {
        Some(e) => (
            format!("nothing accepts connections at {with_port}: {e}"),
            hub,
        ),
        None => (
            format!("the server at {with_port} did not answer as an LCM TCP hub"),
            hub,
        ),
    }
}

fn diagnose_file(target: &str, options: &[(&str, &str)]) -> (String, String) {
    let path = Path::new(target);
    let mode = options
        .iter()
        .find(|(k, _)| *k == "mode")
        .map_or("r", |(_, v)| v);
    if target.is_empty() {
        return (
            "no file path after file://".into(),
            "write file:///absolute/path or file://relative/path".into(),
        );
    }
    match mode {
        "r" if !path.is_file() => (
            format!("`{}` is not a readable file", path.display()),
            "give the path of an existing LCM log (file:///abs/path, or ?mode=w to write one)"
                .into(),
        ),
        "w" => {
            let parent = path
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            if parent.is_dir() {
                (
                    format!("cannot create `{}`", path.display()),
                    "check write permission on the folder".into(),
                )
            } else {
                (
                    format!("folder `{}` does not exist", parent.display()),
                    "create it first".into(),
                )
            }
        }
        "r" => (
            format!("liblcm could not open `{}` as an event log", path.display()),
            "check read permission; see liblcm's message above".into(),
        ),
        other => (
            format!("mode `{other}` is neither r nor w"),
            "use ?mode=r or ?mode=w".into(),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_multicast_route_names_the_ip_route_line() {
        let enodev = std::io::Error::from_raw_os_error(libc::ENODEV);
        let (reason, fix) = explain_udpm_probe(
            Ipv4Addr::new(239, 255, 76, 67),
            7667,
            MulticastProbe::JoinFailed(enodev),
        );
        assert!(
            reason.contains("no route for multicast group 239.255.76.67"),
            "{reason}"
        );
        assert!(fix.contains("ip route add 224.0.0.0/4 dev lo"), "{fix}");
        let (reason, fix) = explain_udpm_probe(
            Ipv4Addr::new(239, 1, 1, 1),
            7667,
            MulticastProbe::Joined { looped_back: false },
        );
        assert!(
            reason.contains("do not come back") && fix.contains("ip route add"),
            "{reason}"
        );
    }

    #[test]
    fn urls_are_checked_before_liblcm_sees_them() {
        assert!(check_url_options("udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304").is_ok());
        assert!(check_url_options("memq://").is_ok());
        assert!(check_url_options("file:///tmp/x.lcmlog?mode=w&speed=0").is_ok());
        let (reason, _) =
            check_url_options("udpm://239.255.76.67:7667?recv_bufsize=1").unwrap_err();
        assert!(reason.contains("no option `recv_bufsize`"), "{reason}");
        let (reason, _) = check_url_options("udpm://?ttl=300").unwrap_err();
        assert!(reason.contains("ttl=300"), "{reason}");
        let (reason, _) = diagnose_create_failure("udpm://10.0.0.1:7667");
        assert!(reason.contains("not an IPv4 multicast address"), "{reason}");
        let (reason, _) = diagnose_create_failure("udpm://239.255.76.67:99999");
        assert!(reason.contains("not a UDP port"), "{reason}");
        let (reason, _) = diagnose_create_failure("file:///nonexistent/dir/x.lcmlog?mode=w");
        assert!(reason.contains("does not exist"), "{reason}");
    }
}

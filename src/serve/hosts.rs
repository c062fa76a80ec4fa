//! Which requests are meant for this server: the `Host` a request names, and the `Origin` of a
//! page that posts an answer.
//!
//! A page the annotator's browser opens elsewhere must neither read the session nor answer for
//! the person. Two checks keep it out:
//!
//! - **Host.** A request names the server it was sent to in its `Host` header. A DNS-rebinding
//!   page (`http://evil.example:8080`, its name re-pointed at this machine) reaches this server,
//!   but names `evil.example:8080`, so only a host that is this server's own is served: a
//!   loopback name or address (`localhost`, `127.0.0.0/8`, `[::1]`), the address the connection
//!   came in on (an IP address of this machine: a page under an IP address can only be this
//!   server's), or a name given with `--allow-host`, each with this server's port; or the
//!   host of `--public-url`, with that URL's port (a reverse proxy in front, often HTTPS,
//!   passes the host people opened).
//! - **Origin.** A browser posting from a page puts that page's origin in `Origin`. This
//!   server's page posts to the host it was loaded from, so an answer is this page's only when
//!   its `Origin` is exactly `http://` and the request's own (checked) `Host`, or exactly the
//!   origin of `--public-url`.

use std::net::{IpAddr, Ipv4Addr, Ipv6Addr};

/// A host other than the loopback ones that may name this server, from `--allow-host`: a DNS
/// name (compared without regard to case, as DNS does) or an IP address.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AllowedHost {
    /// A DNS name, lower-cased.
    Name(String),
    /// An IP address.
    Ip(IpAddr),
}

impl AllowedHost {
    /// `--allow-host`'s value: a DNS name (`annotate.lab.example`) or an IP address (`10.0.0.5`,
    /// `fe80::1` or `[fe80::1]`), without a port (the port is always this server's).
    pub fn parse(text: &str) -> Result<Self, String> {
        let unbracketed = text
            .strip_prefix('[')
            .and_then(|t| t.strip_suffix(']'))
            .unwrap_or(text);
        if let Ok(ip) = unbracketed.parse::<IpAddr>() {
            return Ok(AllowedHost::Ip(ip));
        }
        if text.contains(':') {
            return Err(format!(
                "{text:?}: give the host without a port (the port is always --port's)"
            ));
        }
        let label_ok = |label: &str| {
            !label.is_empty()
                && label.len() <= 63
                && label
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
                && !label.starts_with('-')
                && !label.ends_with('-')
        };
        if text.is_empty() || text.len() > 253 || !text.split('.').all(label_ok) {
            return Err(format!(
                "{text:?} is not a host name (letters, digits, `-` and `_` in labels separated \
                 by dots) nor an IP address"
            ));
        }
        Ok(AllowedHost::Name(text.to_ascii_lowercase()))
    }
}

impl std::fmt::Display for AllowedHost {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AllowedHost::Name(name) => f.write_str(name),
            AllowedHost::Ip(IpAddr::V6(ip)) => write!(f, "[{ip}]"),
            AllowedHost::Ip(ip) => write!(f, "{ip}"),
        }
    }
}

/// The address people open when a reverse proxy stands in front of this server
/// (`--public-url https://study.example.org`): its scheme, host and port.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PublicUrl {
    https: bool,
    /// Lower-cased.
    host: String,
    port: u16,
}

impl PublicUrl {
    /// `--public-url`'s value: `http://` or `https://`, a host name or address, an optional
    /// port, an optional `/` and nothing else (the study's paths are its own).
    pub fn parse(text: &str) -> Result<Self, String> {
        let (https, rest) = if let Some(rest) = text.strip_prefix("https://") {
            (true, rest)
        } else if let Some(rest) = text.strip_prefix("http://") {
            (false, rest)
        } else {
            return Err(format!("{text:?} is not an http:// or https:// URL"));
        };
        let authority = rest.strip_suffix('/').unwrap_or(rest);
        let Some((host, port)) = split_authority(authority) else {
            return Err(format!(
                "{text:?}: give the scheme, the host and an optional port only \
                 (https://study.example.org)"
            ));
        };
        let port = match port {
            None => {
                if https {
                    443
                } else {
                    80
                }
            }
            Some(digits) => digits
                .parse::<u16>()
                .ok()
                .filter(|p| *p > 0 && !digits.starts_with('0'))
                .ok_or_else(|| format!("{text:?}: {digits:?} is not a port"))?,
        };
        let host = match host {
            HostPart::Name(name) => name.to_ascii_lowercase(),
            HostPart::Ip(IpAddr::V6(ip)) => format!("[{ip}]"),
            HostPart::Ip(ip) => ip.to_string(),
        };
        Ok(PublicUrl { https, host, port })
    }

    fn default_port(&self) -> u16 {
        if self.https {
            443
        } else {
            80
        }
    }

    /// The URL, without a trailing `/`.
    pub fn base(&self) -> String {
        let scheme = if self.https { "https" } else { "http" };
        if self.port == self.default_port() {
            format!("{scheme}://{}", self.host)
        } else {
            format!("{scheme}://{}:{}", self.host, self.port)
        }
    }

    /// Whether `authority` (a `Host`) names this URL's host and port.
    fn names(&self, authority: &str) -> bool {
        let (host, port) = match authority.rsplit_once(':') {
            Some((host, port)) if !port.contains(']') => (host, port.parse::<u16>().ok()),
            _ => (authority, Some(self.default_port())),
        };
        host.eq_ignore_ascii_case(&self.host) && port == Some(self.port)
    }
}

/// The hosts that name this server: the loopback ones, the address a connection came in on,
/// and the `--allow-host` ones, all with the port it listens on; and `--public-url`'s.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Hosts {
    port: u16,
    extra: Vec<AllowedHost>,
    public: Option<PublicUrl>,
}

/// The host part of a `Host` header (or of an origin's authority).
#[derive(Debug, PartialEq)]
enum HostPart<'a> {
    Ip(IpAddr),
    Name(&'a str),
}

impl Hosts {
    /// The hosts of a server listening on `port`, also reached by the names in `extra`.
    pub fn new(port: u16, extra: Vec<AllowedHost>) -> Self {
        Hosts {
            port,
            extra,
            public: None,
        }
    }

    /// The same, also reached through a reverse proxy at `public`.
    pub fn behind(mut self, public: Option<PublicUrl>) -> Self {
        self.public = public;
        self
    }

    /// The address people open, when a reverse proxy stands in front.
    pub fn public(&self) -> Option<&PublicUrl> {
        self.public.as_ref()
    }

    /// Whether `origin` (an `Origin` header's value) is this server's page under `host` (the
    /// request's `Host`, already checked with [`Hosts::allows`]).
    pub fn own_origin(&self, origin: &str, host: &str) -> bool {
        match &self.public {
            // Under the public URL's host, only its own origin (its scheme) is the page's.
            Some(public) if public.names(host) => origin.eq_ignore_ascii_case(&public.base()),
            _ => own_origin(origin, host),
        }
    }

    /// The `--allow-host` hosts.
    pub fn extra(&self) -> &[AllowedHost] {
        &self.extra
    }

    /// Whether `authority` (a `Host` header's value: `host:port`, or `host` alone for port 80)
    /// names this server, reached on its address `local` (the connection's own end).
    pub fn allows(&self, authority: &str, local: IpAddr) -> bool {
        if self.public.as_ref().is_some_and(|p| p.names(authority)) {
            return true;
        }
        let Some((host, port)) = split_authority(authority) else {
            return false;
        };
        // No port means the scheme's default, 80. The port must be written as a browser
        // writes it: digits, no leading zero.
        let port_ok = match port {
            None => self.port == 80,
            Some(port) => port == self.port.to_string(),
        };
        if !port_ok {
            return false;
        }
        match host {
            HostPart::Name(name) => {
                name.eq_ignore_ascii_case("localhost")
                    || self
                        .extra
                        .iter()
                        .any(|h| matches!(h, AllowedHost::Name(n) if name.eq_ignore_ascii_case(n)))
            }
            HostPart::Ip(ip) => {
                // A socket bound to `[::]` reports an IPv4 connection's address as IPv4-mapped.
                ip.is_loopback()
                    || ip == local.to_canonical()
                    || self.extra.contains(&AllowedHost::Ip(ip))
            }
        }
    }
}

/// Whether `origin` (an `Origin` header's value) is the page served under `host` (the request's
/// `Host`, already checked with [`Hosts::allows`]): exactly `http://` and that host.
pub fn own_origin(origin: &str, host: &str) -> bool {
    origin
        .strip_prefix("http://")
        .is_some_and(|authority| authority.eq_ignore_ascii_case(host))
}

/// `host[:port]` split, with the host an IPv4 address, a bracketed IPv6 address or a name; `None`
/// for anything else (user info, a path, an unbracketed IPv6 address, an empty host).
fn split_authority(authority: &str) -> Option<(HostPart<'_>, Option<&str>)> {
    let (host, rest) = if let Some(inner) = authority.strip_prefix('[') {
        let (ip, rest) = inner.split_once(']')?;
        (HostPart::Ip(IpAddr::V6(ip.parse::<Ipv6Addr>().ok()?)), rest)
    } else {
        let end = authority.find(':').unwrap_or(authority.len());
        let (host, rest) = authority.split_at(end);
        let part = match host.parse::<Ipv4Addr>() {
            Ok(ip) => HostPart::Ip(IpAddr::V4(ip)),
            Err(_) => HostPart::Name(host),
        };
        (part, rest)
    };
    if let HostPart::Name(name) = host {
        if name.is_empty()
            || !name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b"-._".contains(&b))
        {
            return None;
        }
    }
    let port = match rest {
        "" => None,
        _ => {
            let port = rest.strip_prefix(':')?;
            if port.is_empty() || !port.bytes().all(|b| b.is_ascii_digit()) {
                return None;
            }
            Some(port)
        }
    };
    Some((host, port))
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOOPBACK: IpAddr = IpAddr::V4(Ipv4Addr::LOCALHOST);

    fn host(text: &str) -> AllowedHost {
        AllowedHost::parse(text).expect("a host")
    }

    #[test]
    fn loopback_hosts_with_the_port_name_this_server() {
        let hosts = Hosts::new(8080, Vec::new());
        for own in [
            "127.0.0.1:8080",
            "127.3.4.5:8080",
            "localhost:8080",
            "LocalHost:8080",
            "[::1]:8080",
        ] {
            assert!(hosts.allows(own, LOOPBACK), "{own}");
        }
        for other in [
            "127.0.0.1:8081",
            "127.0.0.1",
            "127.0.0.1:08080",
            "127.0.0.1:",
            "127.1:8080",
            "localhost.:8080",
            "localhost:8080:8080",
            "evil.example:8080",
            "10.0.0.5:8080",
            "[::ffff:10.0.0.5]:8080",
            "::1:8080",
            "user@localhost:8080",
            "localhost:8080/",
            "",
            ":8080",
        ] {
            assert!(!hosts.allows(other, LOOPBACK), "{other}");
        }
        // Port 80 is the default: a browser leaves it out.
        let http = Hosts::new(80, Vec::new());
        assert!(http.allows("localhost", LOOPBACK) && http.allows("localhost:80", LOOPBACK));
        assert!(!hosts.allows("localhost", LOOPBACK));
    }

    #[test]
    fn the_connections_own_address_and_allowed_hosts_name_it_too() {
        let lan: IpAddr = "192.168.1.4".parse().expect("address");
        let hosts = Hosts::new(9000, vec![host("Annotate.Lab.example"), host("[fe80::1]")]);
        assert!(hosts.allows("192.168.1.4:9000", lan));
        assert!(!hosts.allows("192.168.1.5:9000", lan), "another machine's");
        assert!(
            !hosts.allows("192.168.1.4:9000", LOOPBACK),
            "not where it came in"
        );
        // Bound to `[::]`, an IPv4 connection's own address is IPv4-mapped.
        let mapped: IpAddr = "::ffff:192.168.1.4".parse().expect("address");
        assert!(hosts.allows("192.168.1.4:9000", mapped));
        assert!(hosts.allows("annotate.lab.example:9000", lan));
        assert!(hosts.allows("ANNOTATE.lab.example:9000", LOOPBACK));
        assert!(!hosts.allows("annotate.lab.example:9001", lan));
        assert!(!hosts.allows("lab.example:9000", lan), "no suffix matches");
        assert!(!hosts.allows("xannotate.lab.example:9000", lan));
        assert!(hosts.allows("[fe80::1]:9000", lan));
        assert!(!hosts.allows("[fe80::2]:9000", lan));
    }

    #[test]
    fn allowed_hosts_are_names_or_addresses_without_a_port() {
        assert_eq!(
            host("Lab-1.example"),
            AllowedHost::Name("lab-1.example".into())
        );
        assert_eq!(
            host("10.0.0.5"),
            AllowedHost::Ip("10.0.0.5".parse().expect("ip"))
        );
        assert_eq!(host("fe80::1"), host("[fe80::1]"));
        assert_eq!(host("fe80::1").to_string(), "[fe80::1]");
        for bad in [
            "",
            "lab.example:8080",
            "a/b",
            "-lab",
            "lab..example",
            "user@lab",
            ".",
        ] {
            assert!(AllowedHost::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn only_the_page_under_the_requests_own_host_is_its_origin() {
        assert!(own_origin("http://127.0.0.1:8080", "127.0.0.1:8080"));
        assert!(own_origin("http://LOCALHOST:8080", "localhost:8080"));
        for (origin, host) in [
            ("http://localhost:8080", "127.0.0.1:8080"),
            ("http://127.0.0.1:8081", "127.0.0.1:8080"),
            ("https://127.0.0.1:8080", "127.0.0.1:8080"),
            ("http://10.0.0.5:8080", "10.0.0.4:8080"),
            ("http://127.0.0.1:8080/", "127.0.0.1:8080"),
            ("http://127.0.0.1", "127.0.0.1:8080"),
            ("null", "127.0.0.1:8080"),
            ("", "127.0.0.1:8080"),
        ] {
            assert!(!own_origin(origin, host), "{origin} for {host}");
        }
    }

    #[test]
    fn a_public_url_behind_a_proxy_names_this_server_and_its_page() {
        let public = PublicUrl::parse("https://Study.Example.org/").expect("a URL");
        assert_eq!(public.base(), "https://study.example.org");
        let hosts = Hosts::new(8080, Vec::new()).behind(Some(public));
        for host in ["study.example.org", "STUDY.example.org:443"] {
            assert!(hosts.allows(host, LOOPBACK), "{host}");
            assert!(
                hosts.own_origin("https://study.example.org", host),
                "{host}"
            );
        }
        assert!(!hosts.allows("study.example.org:8443", LOOPBACK));
        assert!(!hosts.own_origin("http://study.example.org", "study.example.org"));
        assert!(!hosts.own_origin("https://evil.example", "study.example.org"));
        assert!(hosts.own_origin("http://127.0.0.1:8080", "127.0.0.1:8080"));
        let port = PublicUrl::parse("http://10.1.2.3:8000").expect("a URL");
        assert_eq!(port.base(), "http://10.1.2.3:8000");
        for bad in [
            "ftp://x",
            "https://",
            "https://a.example/path",
            "https://a.example:0",
            "study.example.org",
        ] {
            assert!(PublicUrl::parse(bad).is_err(), "{bad}");
        }
    }
}

//! Which DDS domain and network interface the robot's traffic uses.
//!
//! The G1 talks DDS on domain 0 over its wired 192.168.123.0/24 subnet. A
//! computer with Wi-Fi and Ethernet up would otherwise announce itself and
//! send multicast on both, so the participant can be limited to the addresses
//! of one interface named like the SDK's examples name it (`enp3s0`, `eth0`).

use std::net::IpAddr;

use rustdds::{DomainParticipant, DomainParticipantBuilder};

use crate::error::{Error, Result};

/// The DDS domain and, optionally, the one network interface to use.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DdsNetwork {
    /// The DDS domain (the G1 uses 0).
    pub domain: u16,
    /// The interface's name; `None` uses every interface (rustdds's default).
    pub interface: Option<String>,
}

impl DdsNetwork {
    /// Domain `domain` on every interface.
    pub fn domain(domain: u16) -> DdsNetwork {
        DdsNetwork {
            domain,
            interface: None,
        }
    }

    /// The same domain, limited to the interface called `name`.
    #[must_use]
    pub fn on_interface(mut self, name: impl Into<String>) -> DdsNetwork {
        self.interface = Some(name.into());
        self
    }

    /// Joins the domain: a participant whose discovery announcements,
    /// multicast and advertised unicast locators use only the chosen
    /// interface's IPv4 addresses.
    pub fn participant(&self) -> Result<DomainParticipant> {
        let mut builder = DomainParticipantBuilder::new(self.domain);
        if let Some(name) = &self.interface {
            let addrs = interface_addresses(name)?;
            tracing::info!(interface = %name, ?addrs, "DDS limited to one interface");
            builder = builder.with_only_networks(addrs);
        }
        builder.build().map_err(|e| Error::Dds {
            what: "participant",
            topic: "-".into(),
            message: format!("{e:?}"),
        })
    }
}

/// The IPv4 addresses of the interface called `name` (DDS traffic in rustdds
/// is IPv4 only). An unknown name or an interface without an IPv4 address is
/// an error that lists the interfaces there are.
pub(crate) fn interface_addresses(name: &str) -> Result<Vec<IpAddr>> {
    let interfaces = netdev::get_interfaces();
    let known = || {
        interfaces
            .iter()
            .map(|i| {
                let ips: Vec<String> = i.ipv4.iter().map(|n| n.addr().to_string()).collect();
                format!("{} [{}]", i.name, ips.join(", "))
            })
            .collect::<Vec<_>>()
            .join("; ")
    };
    let Some(found) = interfaces.iter().find(|i| i.name == name) else {
        return Err(Error::Config {
            field: "interface",
            message: format!("no network interface `{name}` here; there are: {}", known()),
        });
    };
    let addrs: Vec<IpAddr> = found.ipv4.iter().map(|n| IpAddr::V4(n.addr())).collect();
    if addrs.is_empty() {
        return Err(Error::Config {
            field: "interface",
            message: format!(
                "network interface `{name}` has no IPv4 address (is it up and configured for \
                 192.168.123.0/24?); interfaces: {}",
                known()
            ),
        });
    }
    Ok(addrs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_has_its_address_and_unknown_names_list_the_others() {
        let lo = interface_addresses("lo").expect("a Linux machine has lo");
        assert!(lo.contains(&IpAddr::from([127, 0, 0, 1])), "{lo:?}");
        let err = interface_addresses("no-such-if0").unwrap_err().to_string();
        assert!(err.contains("no network interface `no-such-if0`"), "{err}");
        assert!(err.contains("lo [127.0.0.1"), "{err}");
    }
}

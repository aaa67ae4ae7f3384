//! UDP in and out: the DTrack input socket (unicast or a multicast group) and the `gl` senders.

use crate::{CliError, Result, err};
use socket2::{Domain, Protocol, Socket, Type};
use std::io::ErrorKind;
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::Duration;

/// The size of the input's receive buffer: the UDP length field's 65 535 bytes, which is more than
/// any datagram the kernel can deliver (65 507 bytes of payload over IPv4, 65 527 over IPv6 without
/// jumbograms, which UDP sockets do not receive), so a receive into it never truncates a datagram.
pub const MAX_UDP_PAYLOAD: usize = 65_535;

/// How often a blocked receive wakes up to check for Ctrl-C.
pub const POLL: Duration = Duration::from_millis(100);

/// Resolves `ADDR:PORT` (a name, an IPv4 address or `[IPv6]`) of a `udp:` or `ws:` argument.
pub fn resolve(what: &str, addr: &str) -> Result<SocketAddr> {
    let mut addrs = addr.to_socket_addrs().map_err(|e| CliError(format!("{what} {addr:?}: expected HOST:PORT ({e})")))?;
    addrs.next().ok_or_else(|| CliError(format!("{what} {addr:?}: the name has no address")))
}

/// Opens the input socket for `udp:ADDR:PORT`. A multicast group address (224.0.0.0/4, ff00::/8)
/// joins the group on the default interface, and the port may be shared with other listeners of
/// the group (SO_REUSEADDR: each gets every datagram). Any other address is bound as given
/// (`0.0.0.0` listens on every interface) and exclusively: a second listener on the same unicast
/// port would silently take the datagrams, so binding a port in use is an error that says so.
/// The receive buffer is enlarged to absorb bursts, and reads time out after [`POLL`].
pub fn open_input(addr: SocketAddr) -> Result<UdpSocket> {
    let what = |e: std::io::Error| CliError(format!("input udp:{addr}: {e}"));
    let socket = Socket::new(Domain::for_address(addr), Type::DGRAM, Some(Protocol::UDP)).map_err(what)?;
    socket.set_reuse_address(addr.ip().is_multicast()).map_err(what)?;
    // A few seconds of 300 Hz input; the kernel may grant less, which is fine.
    let _ = socket.set_recv_buffer_size(4 << 20);
    match addr.ip() {
        IpAddr::V4(group) if group.is_multicast() => {
            socket.bind(&SocketAddr::new(IpAddr::V4(group), addr.port()).into()).map_err(what)?;
            socket.join_multicast_v4(&group, &Ipv4Addr::UNSPECIFIED).map_err(what)?;
        }
        IpAddr::V6(group) if group.is_multicast() => {
            socket.set_only_v6(true).map_err(what)?;
            socket.bind(&SocketAddr::new(IpAddr::V6(Ipv6Addr::UNSPECIFIED), addr.port()).into()).map_err(what)?;
            socket.join_multicast_v6(&group, 0).map_err(what)?;
        }
        _ => socket.bind(&addr.into()).map_err(|e| {
            if e.kind() == ErrorKind::AddrInUse {
                CliError(format!(
                    "input udp:{addr}: port {} is in use by another program (another fingertrack, or a DTrack client?); two listeners on one unicast port would split the datagrams between them: stop the other one or choose another port",
                    addr.port()
                ))
            } else {
                what(e)
            }
        })?,
    }
    let socket: UdpSocket = socket.into();
    socket.set_read_timeout(Some(POLL)).map_err(what)?;
    Ok(socket)
}

/// The receive buffer the kernel granted `socket` (bytes), if it says.
pub fn receive_buffer_bytes(socket: &UdpSocket) -> Option<usize> {
    socket2::SockRef::from(socket).recv_buffer_size().ok()
}

/// Counters of one UDP destination.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SendStats {
    pub sent: u64,
    /// The socket's send buffer was full (the datagram was not sent; never waited for).
    pub dropped: u64,
    /// Other send errors (no route, refused, ...).
    pub errors: u64,
}

/// One `--output udp:HOST:PORT` destination. Sends never block: a full send buffer drops the
/// datagram and counts it.
pub struct UdpSender {
    socket: UdpSocket,
    dest: SocketAddr,
    pub stats: SendStats,
}

impl UdpSender {
    /// A sender to `dest` (unicast, or a multicast group with TTL 1 and loopback on, so clients on
    /// the same machine hear it).
    pub fn open(dest: SocketAddr) -> Result<UdpSender> {
        let what = |e: std::io::Error| CliError(format!("output udp:{dest}: {e}"));
        let local: SocketAddr = if dest.is_ipv4() { (Ipv4Addr::UNSPECIFIED, 0).into() } else { (Ipv6Addr::UNSPECIFIED, 0).into() };
        let socket = UdpSocket::bind(local).map_err(what)?;
        if dest.port() == 0 {
            return err(format!("output udp:{dest}: port 0 is not a destination"));
        }
        match dest.ip() {
            IpAddr::V4(g) if g.is_multicast() => {
                socket.set_multicast_loop_v4(true).map_err(what)?;
                socket.set_multicast_ttl_v4(1).map_err(what)?;
            }
            IpAddr::V6(g) if g.is_multicast() => socket.set_multicast_loop_v6(true).map_err(what)?,
            _ => {}
        }
        socket.set_nonblocking(true).map_err(what)?;
        Ok(UdpSender { socket, dest, stats: SendStats::default() })
    }

    /// The destination.
    pub fn dest(&self) -> SocketAddr {
        self.dest
    }

    /// Sends one datagram; returns the error of a failed send (already counted).
    pub fn send(&mut self, datagram: &[u8]) -> Option<std::io::Error> {
        match self.socket.send_to(datagram, self.dest) {
            Ok(_) => {
                self.stats.sent += 1;
                None
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                self.stats.dropped += 1;
                None
            }
            Err(e) => {
                self.stats.errors += 1;
                Some(e)
            }
        }
    }
}

/// The kernel's count of datagrams dropped on one input socket because its receive buffer was
/// full. Linux: the socket's `drops` column in `/proc/net/udp` (or `udp6`), found by the socket's
/// inode. Elsewhere it is not available ([`KernelDrops::available`] is false, and the summary says
/// so).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KernelDrops {
    #[cfg(target_os = "linux")]
    inode: Option<u64>,
    #[cfg(target_os = "linux")]
    table: &'static str,
}

impl KernelDrops {
    /// Watches `socket`.
    pub fn watch(socket: &UdpSocket) -> KernelDrops {
        #[cfg(target_os = "linux")]
        {
            use std::os::fd::AsRawFd;
            let inode = std::fs::read_link(format!("/proc/self/fd/{}", socket.as_raw_fd()))
                .ok()
                .and_then(|l| l.to_str().and_then(|s| s.strip_prefix("socket:[")).and_then(|s| s.strip_suffix(']')).and_then(|s| s.parse().ok()));
            let v6 = socket.local_addr().is_ok_and(|a| a.is_ipv6());
            KernelDrops { inode, table: if v6 { "/proc/net/udp6" } else { "/proc/net/udp" } }
        }
        #[cfg(not(target_os = "linux"))]
        {
            let _ = socket;
            KernelDrops {}
        }
    }

    /// True when [`KernelDrops::read`] can say anything on this platform.
    pub fn available(&self) -> bool {
        self.read().is_some()
    }

    /// Datagrams dropped so far, if known.
    pub fn read(&self) -> Option<u64> {
        #[cfg(target_os = "linux")]
        {
            let inode = self.inode?;
            let table = std::fs::read_to_string(self.table).ok()?;
            table.lines().skip(1).find_map(|line| {
                let cols: Vec<&str> = line.split_whitespace().collect();
                (cols.get(9)?.parse::<u64>().ok()? == inode).then(|| cols.last()?.parse().ok())?
            })
        }
        #[cfg(not(target_os = "linux"))]
        None
    }
}

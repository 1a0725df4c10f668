//! The live view's front door. Foxglove's SDK server (which serves the log's channels) speaks
//! the Foxglove WebSocket protocol under the subprotocol names `foxglove.sdk.v1` and
//! `foxglove.sdk.v1.1`; Lichtblick, older Foxglove apps and most third-party clients ask for
//! `foxglove.websocket.v1`, the same protocol under its former name, and the SDK server turns
//! them away (HTTP 400). The front listens on the user's address, renames the offer in the
//! opening handshake (and the server's answer back), then passes the bytes through untouched:
//! the WebSocket accept key does not depend on the subprotocol, and the frames are the same.

use std::net::SocketAddr;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::task::JoinSet;

/// The former name of the protocol.
pub const LEGACY: &str = "foxglove.websocket.v1";
/// Its name in Foxglove's SDK.
const SDK: &str = "foxglove.sdk.v1";
/// Largest opening handshake taken, bytes.
const MAX_HEAD: usize = 16 * 1024;

/// The request with `foxglove.websocket.v1` offered as `foxglove.sdk.v1` (when the client
/// did not offer the SDK names itself), and whether it was renamed.
pub fn rename_offer(head: &str) -> (String, bool) {
    let mut renamed = false;
    let lines: Vec<String> = head
        .split("\r\n")
        .map(|line| {
            let Some((name, value)) = line.split_once(':') else {
                return line.to_string();
            };
            if !name.trim().eq_ignore_ascii_case("sec-websocket-protocol") {
                return line.to_string();
            }
            let offered: Vec<&str> = value.split(',').map(str::trim).collect();
            if offered.contains(&LEGACY) && !offered.iter().any(|o| o.starts_with(SDK)) {
                renamed = true;
                let v: Vec<&str> = offered
                    .iter()
                    .map(|o| if *o == LEGACY { SDK } else { o })
                    .collect();
                format!("{name}: {}", v.join(", "))
            } else {
                line.to_string()
            }
        })
        .collect();
    (lines.join("\r\n"), renamed)
}

/// The server's answer with `foxglove.sdk.v1` named back `foxglove.websocket.v1`.
pub fn rename_answer(head: &str) -> String {
    head.split("\r\n")
        .map(|line| match line.split_once(':') {
            Some((name, value))
                if name.trim().eq_ignore_ascii_case("sec-websocket-protocol")
                    && value.trim() == SDK =>
            {
                format!("{name}: {LEGACY}")
            }
            _ => line.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\r\n")
}

/// Reads up to the end of an HTTP head (`\r\n\r\n`): the head, and what came after it.
async fn read_head(s: &mut TcpStream) -> std::io::Result<(String, Vec<u8>)> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    loop {
        if let Some(i) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let rest = buf.split_off(i + 4);
            let head = String::from_utf8_lossy(&buf[..i]).into_owned();
            return Ok((head, rest));
        }
        if buf.len() > MAX_HEAD {
            return Err(std::io::Error::other("handshake too large"));
        }
        let n = s.read(&mut chunk).await?;
        if n == 0 {
            return Err(std::io::ErrorKind::UnexpectedEof.into());
        }
        buf.extend_from_slice(&chunk[..n]);
    }
}

async fn pass(mut client: TcpStream, backend: SocketAddr) -> std::io::Result<()> {
    let (head, early) = read_head(&mut client).await?;
    let (head, renamed) = rename_offer(&head);
    let mut server = TcpStream::connect(backend).await?;
    server.write_all(head.as_bytes()).await?;
    server.write_all(b"\r\n\r\n").await?;
    server.write_all(&early).await?;
    let (answer, after) = read_head(&mut server).await?;
    let answer = if renamed {
        rename_answer(&answer)
    } else {
        answer
    };
    client.write_all(answer.as_bytes()).await?;
    client.write_all(b"\r\n\r\n").await?;
    client.write_all(&after).await?;
    tokio::io::copy_bidirectional(&mut client, &mut server).await?;
    Ok(())
}

/// Serves the front on `listener` for the SDK server at `backend`, until the task is
/// aborted (which ends every connection with it).
pub async fn front(listener: TcpListener, backend: SocketAddr) {
    let mut conns = JoinSet::new();
    loop {
        tokio::select! {
            got = listener.accept() => {
                if let Ok((c, _)) = got {
                    let _ = c.set_nodelay(true);
                    conns.spawn(async move {
                        let _ = pass(c, backend).await;
                    });
                }
            }
            Some(_) = conns.join_next(), if !conns.is_empty() => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const REQ: &str = "GET / HTTP/1.1\r\nHost: 127.0.0.1:8765\r\nUpgrade: websocket\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==";

    #[test]
    fn the_former_name_is_offered_under_the_sdk_name_and_answered_back() {
        let (r, renamed) = rename_offer(REQ);
        assert!(renamed);
        assert!(
            r.contains("Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n"),
            "{r}"
        );
        assert!(r.contains("Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ=="));
        let ans = "HTTP/1.1 101 Switching Protocols\r\nsec-websocket-protocol: foxglove.sdk.v1";
        assert!(rename_answer(ans).ends_with("sec-websocket-protocol: foxglove.websocket.v1"));
    }

    #[test]
    fn a_client_that_speaks_the_sdk_names_passes_unchanged() {
        let req = REQ.replace(LEGACY, "foxglove.websocket.v1, foxglove.sdk.v1.1");
        assert_eq!(rename_offer(&req), (req.clone(), false));
        let other = REQ.replace(LEGACY, "something.else");
        assert_eq!(rename_offer(&other), (other.clone(), false));
    }
}

"""MAVLink 2 signing interoperates with pymavlink's implementation, with MAVProxy's
passphrase-to-key convention."""

from __future__ import annotations

import hashlib

from mwtool import mav, run

PASSPHRASE = "morphwing test key"


def key_file(tmp_path, text=PASSPHRASE):
    p = tmp_path / "key.txt"
    p.write_text(text + "\n")
    return p


def signed_stream(key: bytes, link_id=3, n=5, sign=True):
    m, buf, m2 = mav(sysid=1, compid=1)
    if sign:
        m.signing.secret_key = key
        m.signing.sign_outgoing = True
        m.signing.link_id = link_id
        import time
        m.signing.timestamp = int((time.time() - 1420070400) * 100000)
    for i in range(n):
        m.attitude_send(i, 0.1, 0.2, 0.3, 0, 0, 0)
    return bytes(buf.data)


def test_pymavlink_signed_frames_verify_and_wrong_ones_are_rejected(tmp_path):
    key = hashlib.sha256(PASSPHRASE.encode("ascii")).digest()  # MAVProxy's convention
    f = tmp_path / "signed.bin"
    f.write_bytes(signed_stream(key))
    lines, _ = run("verify", "--key", key_file(tmp_path), f)
    assert len(lines) == 5 and all(l["ok"] and l["signed"] for l in lines), lines

    # Hex key file of the same key: same verdicts.
    hexf = tmp_path / "key.hex"
    hexf.write_text(key.hex())
    lines, _ = run("verify", "--key", hexf, f)
    assert all(l["ok"] for l in lines)

    # Wrong key: every frame rejected as badly signed.
    lines, _ = run("verify", "--key", key_file(tmp_path, "other"), f)
    assert len(lines) == 5 and not any(l["ok"] for l in lines)
    assert all("bad signature" in l["error"] for l in lines)

    # Unsigned frames rejected.
    u = tmp_path / "unsigned.bin"
    u.write_bytes(signed_stream(key, sign=False))
    lines, _ = run("verify", "--key", key_file(tmp_path), u)
    assert len(lines) == 5 and all(not l["ok"] and "unsigned" in l["error"] for l in lines)

    # Replay: the same signed frames twice; the second copy is rejected.
    r = tmp_path / "replay.bin"
    r.write_bytes(f.read_bytes() * 2)
    lines, _ = run("verify", "--key", key_file(tmp_path), r)
    assert [l["ok"] for l in lines] == [True] * 5 + [False] * 5
    assert all("replayed" in l["error"] for l in lines[5:])

    # Through the converter: rejected frames are counted, not converted.
    lines, _ = run("convert", "--key", key_file(tmp_path, "other"), f)
    link = [l for l in lines if l["topic"] == "link"][0]
    assert link["msg"]["signature_errors"] == 5 and link["rejected"] == 5
    assert not [l for l in lines if l["topic"] == "imu/data"]


def test_frames_signed_by_morphwing_verify_in_pymavlink(tmp_path):
    key = hashlib.sha256(PASSPHRASE.encode("ascii")).digest()
    plain = tmp_path / "plain.bin"
    plain.write_bytes(signed_stream(key, sign=False))
    out = tmp_path / "ours.bin"
    run("sign", "--key", key_file(tmp_path), "--link-id", "7", plain, out)

    def decode_all(secret):
        m, _, m2 = mav(sysid=9, compid=9)
        m.signing.secret_key = secret
        m.signing.sign_outgoing = False
        import time
        m.signing.timestamp = int((time.time() - 1420070400) * 100000)
        good, bad = [], 0
        data = out.read_bytes()
        for b in data:
            try:
                msg = m.parse_char(bytes([b]))
            except m2.MAVError:
                bad += 1
                continue
            if msg is not None and msg.get_type() != "BAD_DATA":
                good.append(msg)
        return good, bad

    good, bad = decode_all(key)
    assert len(good) == 5 and bad == 0
    assert all(g._signed and g._link_id == 7 for g in good)
    assert [g.time_boot_ms for g in good] == list(range(5))
    good, bad = decode_all(hashlib.sha256(b"wrong").digest())
    assert len(good) == 0

"""Headless Chromium as the tests start it: the flags that keep it off this machine's closed
network (background networking, component updates, sync, QUIC) and without a GPU or sandbox
(the tests run as root)."""

HEADLESS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)

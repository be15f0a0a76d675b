"""Device drivers over a transport chosen by URL."""

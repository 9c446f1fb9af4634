"""The live server: sources, the estimator loop, WebSocket, Zenoh, storage and REST around the pure core."""

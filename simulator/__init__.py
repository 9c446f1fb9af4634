"""A physically based synthetic trampoline, camera and jumper. It renders what a camera would see."""

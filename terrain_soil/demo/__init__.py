"""Demo scenarios, the demo vehicle and the main-job demo."""

// training tests: being written (learning)

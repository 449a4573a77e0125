// plots: being written (learning)

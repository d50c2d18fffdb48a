# Learned, map-only: VoteNet as the student report used it (farthest point sampling, ball query, PointNet++
# set abstraction, Hough voting, vote-cluster proposals), in pure PyTorch on the CPU, on 20,000 points drawn
# from the map. Trained on random rooms only on a short CPU schedule (experiments/train_votenet.py); weights
# semmap/data/models/votenet/.
name: votenet

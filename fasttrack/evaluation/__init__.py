"""fasttrack.evaluation"""

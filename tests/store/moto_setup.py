#!/usr/bin/env python3
"""Prepares a moto S3 server for the S3 transport tests: an IAM user allowed s3:*, its access
key, a bucket, and objects uploaded with that key (KEY=FILE, or KEY=FOLDER for every file under
it). Prints "ACCESS_KEY SECRET" on stdout.

moto starts checking signatures after INITIAL_NO_AUTH_ACTION_COUNT requests; this script makes
exactly three before it has a key (create_user, put_user_policy, create_access_key), so the
server must be started with INITIAL_NO_AUTH_ACTION_COUNT=3."""
import json
import os
import sys

import boto3


def main():
    endpoint, bucket, *puts = sys.argv[1:]
    anon = dict(endpoint_url=endpoint, region_name="us-east-1", aws_access_key_id="setup",
                aws_secret_access_key="setup")
    iam = boto3.client("iam", **anon)
    iam.create_user(UserName="gridleap")
    policy = {"Version": "2012-10-17",
              "Statement": [{"Effect": "Allow", "Action": "s3:*", "Resource": "*"}]}
    iam.put_user_policy(UserName="gridleap", PolicyName="s3", PolicyDocument=json.dumps(policy))
    key = iam.create_access_key(UserName="gridleap")["AccessKey"]
    s3 = boto3.client("s3", endpoint_url=endpoint, region_name="us-east-1",
                      aws_access_key_id=key["AccessKeyId"], aws_secret_access_key=key["SecretAccessKey"])
    s3.create_bucket(Bucket=bucket)
    for p in puts:
        name, path = p.split("=", 1)
        # A folder (an OME-Zarr image) is uploaded object by object under KEY/.
        files = [(name, path)]
        if os.path.isdir(path):
            files = [(name + "/" + os.path.relpath(os.path.join(d, f), path), os.path.join(d, f))
                     for d, _, fs in os.walk(path) for f in fs]
        for key_name, local in files:
            with open(local, "rb") as f:
                s3.put_object(Bucket=bucket, Key=key_name, Body=f.read())
    print(key["AccessKeyId"], key["SecretAccessKey"])


if __name__ == "__main__":
    main()
